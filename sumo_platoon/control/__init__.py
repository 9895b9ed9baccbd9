"""The control layer: pure numpy, no simulator, no files.

- :mod:`.law`      the paper's switched feedback, eq. (1), and its generalization (decay laws)
- :mod:`.options`  the law's settings per vehicle, and the actuator and sensor models
- :mod:`.profile`  the desired speed profile v_d(x), made Lipschitz, and v_d(x, t) after a limit change
- :mod:`.target`   the target curve Gamma* and the platoon's initial state
- :mod:`.theorem`  the theorem's hypotheses and bounds, and the steady state q = 1/T, k = 1/(T v_d)
- :mod:`.safety`   speed caps that keep a vehicle able to stop in time
- :mod:`.user_law` your own law in place of the paper's, imported by name and checked
- :mod:`.laws`     example laws for ``[controller] law`` (a linear constant-time-headway ACC)
"""
from .law import (CAPPED, DECAY_LAWS, LEADER, LINEAR, MODE_NAMES, SATURATED, SPACING, SPEED, SUMO_DRIVEN, TANH,
                  Feedback,
                  decay_flow, decay_rate, delta, generalized_feedback, predecessor_states, spacing_error,
                  step_exact_speeds, switched_feedback)
from .options import LAW_KEYS, Actuator, ControlOptions, Sensor
from .profile import BlendedProfile, ProfileError, SpeedProfile
from .safety import cap_speeds, stopping_speed
from .target import PlacementError, check_fits, initial_state, perturb, target_curve
from .theorem import (Guarantees, assess, control_bound, deltas, distance_to_target, steady_density, steady_flow,
                      steady_spacing)

__all__ = [
    "CAPPED", "DECAY_LAWS", "LEADER", "LINEAR", "MODE_NAMES", "SATURATED", "SPACING", "SPEED", "SUMO_DRIVEN", "TANH", "Feedback",
    "decay_flow", "decay_rate", "delta", "generalized_feedback", "predecessor_states", "spacing_error",
    "step_exact_speeds", "switched_feedback", "LAW_KEYS", "Actuator", "ControlOptions", "Sensor",
    "BlendedProfile", "ProfileError", "SpeedProfile", "cap_speeds", "stopping_speed", "PlacementError",
    "check_fits", "initial_state", "perturb", "target_curve", "Guarantees", "assess", "control_bound", "deltas",
    "distance_to_target", "steady_density", "steady_flow", "steady_spacing",
]
