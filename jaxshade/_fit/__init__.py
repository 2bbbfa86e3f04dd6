"""Inverse problems with optimistix: fit render parameters to target images.

A flat namespace over small modules: ``model`` (the RenderModel protocol), ``residuals``,
``parameterisations`` and ``select`` (what to fit and how), ``solvers`` (one optimistix solve
per topology), ``refresh`` (``fit``: the topology-refresh outer loop), ``cramer_rao``.
"""

from .cramer_rao import cramer_rao as cramer_rao
from .model import RenderModel as RenderModel
from .parameterisations import AbstractParameterisation as AbstractParameterisation
from .parameterisations import Identity as Identity
from .parameterisations import Positive as Positive
from .parameterisations import UnitDirection as UnitDirection
from .parameterisations import Unknowns as Unknowns
from .parameterisations import default_parameterisation as default_parameterisation
from .refresh import FitError as FitError
from .refresh import FitResult as FitResult
from .refresh import OuterStep as OuterStep
from .refresh import StepInfo as StepInfo
from .refresh import fit as fit
from .refresh import value_as_numpy as value_as_numpy
from .residuals import ResidualData as ResidualData
from .residuals import fitted_residuals as fitted_residuals
from .residuals import image_residuals as image_residuals
from .residuals import residual_data as residual_data
from .residuals import sum_of_squares_loss as sum_of_squares_loss
from .select import Selection as Selection
from .select import select_ambient as select_ambient
from .select import select_bump_table as select_bump_table
from .select import select_light_direction as select_light_direction
from .select import select_light_intensity as select_light_intensity
from .select import select_light_position as select_light_position
from .solvers import default_solver as default_solver
from .solvers import matrix_free_linear_solver as matrix_free_linear_solver
