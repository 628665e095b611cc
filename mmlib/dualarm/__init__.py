"""Dual-arm coordinated carrying of a flexible object (seed 001).

Public API::

    from mmlib.dualarm import DualArmParams, simulate, run_grid
    res = simulate(DualArmParams(mass_kg=11.0, stiffness_N_m=1e5, control="coupled"))
    res.summary          # SPEC §3 dual-arm keys
    res.csv()            # time series (CSV_COLUMNS)
"""

from .controller import CONTROLS as CONTROLS
from .controller import ControllerParams as ControllerParams
from .controller import GainCheck as GainCheck
from .controller import check_gains as check_gains
from .controller import coupled_model as coupled_model
from .model import ArmModel as ArmModel
from .model import ArmParams as ArmParams
from .model import load_arm as load_arm
from .model import load_named_arm as load_named_arm
from .plant import ObjectParams as ObjectParams
from .plant import Plant as Plant
from .simulate import CSV_COLUMNS as CSV_COLUMNS
from .simulate import SUMMARY_KEYS as SUMMARY_KEYS
from .simulate import DualArmParams as DualArmParams
from .simulate import DualArmResult as DualArmResult
from .simulate import simulate as simulate
from .study import StudyResult as StudyResult
from .study import run_grid as run_grid
from .task import TaskParams as TaskParams
