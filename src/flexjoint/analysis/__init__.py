"""Analysis of closed-loop runs: metrics."""

from .metrics import Metrics as Metrics
from .metrics import compute_metrics as compute_metrics
from .metrics import settling_time as settling_time
