"""Laws that break the contract of ``[controller] law``, for the tests of its checks."""
import numpy as np


def one_short(x, y, v_d, dv_d, time_headway, x_ahead, y_ahead, speed_gain=1.0, spacing_gain=1.0):
    return np.zeros(len(x) - 1), np.zeros(len(x) - 1, dtype=np.int8)


def blows_up(x, y, v_d, dv_d, time_headway, x_ahead, y_ahead, speed_gain=1.0, spacing_gain=1.0):
    accel = np.zeros(len(x))
    accel[-1] = np.nan
    return accel, np.zeros(len(x), dtype=np.int8)


def odd_modes(x, y, v_d, dv_d, time_headway, x_ahead, y_ahead, speed_gain=1.0, spacing_gain=1.0):
    return np.zeros(len(x)), np.full(len(x), 7)


def two_arguments(x, y):
    return x, y


def cruise(x, y, v_d, dv_d, time_headway, x_ahead, y_ahead, speed_gain=1.0, spacing_gain=1.0):
    """Speed control alone on the arrays it gets: u = v*v_d' - k1*(v - v_d)."""
    return y * dv_d - speed_gain * (y - v_d), np.zeros(len(x), dtype=np.int8)
