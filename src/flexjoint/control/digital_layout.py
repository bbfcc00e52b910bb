"""Slots of the vectors the compiled digital step reads and writes (no compiled code here,
so the controller object can be built without loading the kernels)."""

# slots of the ``memory`` vector
HELD_Q = 0
HELD_THETA = 1
LAST_COMMAND = 2
LAST_DEFICIT = 3
BAD_Q = 4
BAD_THETA = 5
LIMITED = 6
FAULTS = 7
OUTPUTS = 8  # v0..v3 of the last sample
MEMORY_SIZE = 12

# slots of the ``limits`` vector
TORQUE_LIMIT = 0
RATE_STEP = 1
MEASUREMENT_BOUND = 2
DELAY = 3
FROZEN_FIRST = 4  # states held while the command is limited (conditional integration)
FROZEN_LAST = 5
LIMITS_SIZE = 6
