"""Sun studies: every polygon's sunlit fraction over a period, on one machine or a Dask cluster.

See ``docs/sun-study.md``. No JAX here: the clipper (:mod:`jaxshade.topology`) does the work.
"""

from ._chunk import StudyScene as StudyScene
from ._chunk import check_fractions as check_fractions
from ._chunk import chunk_fractions as chunk_fractions
from ._chunk import study_scene as study_scene
from ._engine import AbstractEngine as AbstractEngine
from ._engine import DaskCluster as DaskCluster
from ._engine import InProcess as InProcess
from ._solar import SUN_MODELS as SUN_MODELS
from ._solar import check_site as check_site
from ._solar import sun_directions as sun_directions
from ._store import ResumeStore as ResumeStore
from ._study import DEFAULT_CHUNK as DEFAULT_CHUNK
from ._study import StudyPlan as StudyPlan
from ._study import SunStudy as SunStudy
from ._study import plan_study as plan_study
from ._study import run_study as run_study
from ._study import sun_study as sun_study
from ._tiles import casters_of as casters_of
from ._tiles import receiver_tiles as receiver_tiles
from ._tiles import sub_scene as sub_scene
from ._times import parse_time as parse_time
from ._times import step_grid as step_grid
from ._writers import energyplus_csv as energyplus_csv
from ._writers import energyplus_layout as energyplus_layout
from ._writers import study_csv as study_csv
