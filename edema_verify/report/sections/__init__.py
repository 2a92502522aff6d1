"""The report's sections, one module each; :data:`ORDER` is the order they appear in."""
from __future__ import annotations

from .certification import Certification, DynamicCertification
from .claims import Claims
from .comparison import Comparison, DynamicComparison
from .convergence import Convergence
from .damage import DamageMap, Existence
from .dynamics import Dynamics
from .environment import Environment
from .exact import ExactComparison
from .lesion import LesionAnswers
from .periphery import Periphery
from .profiles import Profiles, SmallStrainCounterpart
from .scaling import Scaling
from .stress import Stress
from .workprecision import WorkPrecision

#: every section, in report order (each decides for itself whether it applies)
ORDER = [Profiles, SmallStrainCounterpart, Periphery, Dynamics, Comparison, DynamicComparison, ExactComparison,
         WorkPrecision, Certification, DynamicCertification, Scaling, Stress, Convergence, DamageMap, Existence,
         LesionAnswers, Claims, Environment]
