"""Design of the EID controller from the nominal model, (16)-(47)."""

from .certificate import StabilityCertificate as StabilityCertificate
from .certificate import certify as certify
from .certificate import hinf_norm as hinf_norm
from .eid import EIDDesign as EIDDesign
from .eid import EIDSettings as EIDSettings
from .eid import ObserverStart as ObserverStart
from .eid import TrackerStart as TrackerStart
from .error_system import ErrorSystem as ErrorSystem
from .filters import FilterKind as FilterKind
from .filters import LowPassFilter as LowPassFilter
from .gains import FeedbackWeights as FeedbackWeights
from .gains import ObserverWeighting as ObserverWeighting
from .gains import ObserverWeights as ObserverWeights
from .gains import feedback_gain as feedback_gain
from .gains import observer_gain as observer_gain
