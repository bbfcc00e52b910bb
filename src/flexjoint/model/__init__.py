"""Plant model of the uncertain flexible-joint manipulator, (1)-(8)."""

from .disturbance import Constant as Constant
from .disturbance import Disturbances as Disturbances
from .disturbance import Sinusoid as Sinusoid
from .disturbance import Sum as Sum
from .disturbance import Term as Term
from .disturbance import Velocity as Velocity
from .disturbance import Viscous as Viscous
from .params import Perturbation as Perturbation
from .params import PerturbationMode as PerturbationMode
from .params import PlantParameters as PlantParameters
from .plant import InitialState as InitialState
from .plant import plant_accelerations as plant_accelerations
