"""Inverse problems with optimistix: fit render parameters to target images.

A flat namespace over small modules: ``model`` (the RenderModel protocol), ``residuals``,
``parameterisations`` and ``select`` (what to fit and how), ``solvers`` (one optimistix solve
per topology, and the :class:`CompiledSteps` cache), ``refresh`` (``fit``: the
topology-refresh outer loop), ``cramer_rao``; problems built on them: ``stacked`` (several
renders as one model) and ``bump_problem`` (the bump-table fit and its null modes); for
tables the images only partly determine: ``identifiability`` (rank, determined subspace,
determination map; dense SVD or JᵀJ without a dense Jacobian), ``coloured`` (a sparse J from a
few JVPs), ``min_norm`` (minimum-norm LM) and ``bump_min_norm`` (the ``fit-bump`` fit).
Light fits that find the global answer: ``verdict`` (converged / local_minimum /
not_converged, against the noise), ``feasible``, ``screen`` and ``search_stages`` under
``search`` (``search_fit`` with ``LocalSearch``, ``GlobalSearch``, ``AutoSearch``), and
``select_joint`` (several lights and strengths at once). They are imported from their own
modules (or as ``jaxshade.search_fit`` etc.), not from here, so a plain fit does not load
scipy's quasi-random sequences.
"""

from .bump_min_norm import BumpFit as BumpFit
from .bump_min_norm import fit_bump_table as fit_bump_table
from .bump_problem import BumpProblem as BumpProblem
from .bump_problem import build_problem as build_problem
from .bump_problem import null_modes as null_modes
from .bump_problem import remove_null as remove_null
from .coloured import ColouredGram as ColouredGram
from .cramer_rao import CramerRaoBound as CramerRaoBound
from .cramer_rao import cramer_rao as cramer_rao
from .cramer_rao import cramer_rao_bound as cramer_rao_bound
from .identifiability import BlockGram as BlockGram
from .identifiability import DenseSVD as DenseSVD
from .identifiability import GramEigh as GramEigh
from .identifiability import Identifiability as Identifiability
from .min_norm import MinNormResult as MinNormResult
from .min_norm import min_norm_least_squares as min_norm_least_squares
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
from .residuals import ResidualData as ResidualData
from .residuals import fitted_residuals as fitted_residuals
from .residuals import image_residuals as image_residuals
from .residuals import residual_data as residual_data
from .select import Selection as Selection
from .select import select_ambient as select_ambient
from .select import select_area_light as select_area_light
from .select import select_bump_table as select_bump_table
from .select import select_light_direction as select_light_direction
from .select import select_light_intensity as select_light_intensity
from .select import select_light_position as select_light_position
from .solvers import CompiledSteps as CompiledSteps
from .solvers import clear_caches as clear_caches
from .solvers import default_solver as default_solver
from .solvers import matrix_free_linear_solver as matrix_free_linear_solver
from .stacked import StackedModel as StackedModel
