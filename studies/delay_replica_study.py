"""Can delay compensation make the paper's law safe with real delays?  A numpy replica.

A platoon under the paper's switched law (T = 1 s) with the realism models of
the controller (``sumo_platoon.control.options``: saturation +2.5 / -6 m/s^2, a
first-order lag, Gaussian sensor noise then a delay of whole steps) is moved
the way SUMO moves it (Euler ``x += v_new*dt``), without SUMO, in two cases:

* ``flat``: v_d = 20 m/s everywhere, vehicle 3 displaced 10 m forward at t = 0
  (the paper's scenario 2 on a flat profile);
* ``ramp``: the paper's scenario 1, starting on the target curve 100 m before
  a 20 -> 10 m/s ramp of 500 m (zone 3000-5500 m, back up to 20 m/s after it).

For each sensor delay it compares the law on the stale measurements
(``none``) with the law on the :class:`~sumo_platoon.control.delay.DelayPredictor`'s
present: radar filter only (``radar``), with the predecessor's commands over a
lossless V2V channel (``v2v``), and over a channel with bursty loss
(``v2v-loss``).  Printed per run: pairs that touched (bumper gap < 0) and
when first, the smallest bumper gap and the followers' headway band up to the
first contact (all of the run if none; flat: vehicles 5..n, those not
displaced at t = 0), and the share of vehicle-steps whose predecessor
estimate came from V2V.

The filter's own-model noise defaults to 1e-4 m^2/s^3: here, as in SUMO, the
plant is exactly the actuator model; ``--model-lag`` makes it wrong, and
``--model-accel-psd 0.1`` is the setting that tolerates that (see
docs/theory/delay-compensation.md).

    python studies/delay_replica_study.py --vehicles 10
    python studies/delay_replica_study.py --vehicles 100 --cases ramp --delays 0.1
"""
from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from sumo_platoon.control.options import Actuator, ControlOptions, Sensor
from sumo_platoon.control import switched_feedback
from sumo_platoon.control.delay import (SOURCE_V2V, ActuatorModel, DelayPredictor, GilbertElliott,
                                        RadarKalman, V2VChannel)

DT = 0.1            # [s] SUMO step
T = 1.0             # [s] time headway
LENGTH = 5.0        # [m] vehicle length (gap = spacing - length)
V0 = 20.0           # [m/s]
# the paper's work zone: 20 -> 10 m/s over 2500-3000 m, 10 m/s to 5500 m, back to 20 by 6000 m
RAMP_X = np.array([2500.0, 3000.0, 5500.0, 6000.0])
RAMP_V = np.array([20.0, 10.0, 10.0, 20.0])


def profile(case: str, x):
    """v_d(x) [m/s] and v_d'(x) [1/s] of a case."""
    if case == "flat":
        return np.full(x.shape, V0), np.zeros(x.shape)
    slope = np.diff(RAMP_V) / np.diff(RAMP_X)
    piece = np.searchsorted(RAMP_X, x, side="right") - 1
    inside = (piece >= 0) & (piece < slope.size)
    return np.interp(x, RAMP_X, RAMP_V), np.where(inside, slope[np.clip(piece, 0, slope.size - 1)], 0.0)


def run(case, n, delay, comp, args, end):
    idx = np.arange(n)
    lead = 2400.0 if case == "ramp" else 0.0
    x = lead - T * V0 * idx
    if case == "flat":
        x[2] += 10.0                       # vehicle 3, 10 m forward
    y = np.full(n, V0)
    opt = replace(ControlOptions.paper(n), max_accel=2.5, max_decel=6.0, lag=args.lag,
                  gap_noise=args.gap_noise, speed_noise=args.speed_noise, delay=delay, seed=args.seed)
    actuator, sensor = Actuator(n, opt, DT), Sensor(n, opt, DT)
    pred = channel = None
    if comp != "none":
        model = ActuatorModel(DT, args.lag if args.model_lag is None else args.model_lag, 2.5, 6.0)
        kf = RadarKalman(n, DT, gap_noise=args.gap_noise, speed_noise=args.speed_noise, jerk_psd=args.jerk_psd,
                         model_accel_psd=args.model_accel_psd, ballistic=False, range_rate=False)
        if comp.startswith("v2v"):
            loss = (GilbertElliott.from_loss(n, loss_rate=args.loss, burst_length=args.burst, seed=args.seed)
                    if comp == "v2v-loss" else None)
            channel = V2VChannel(n, DT, rate=args.rate, latency=args.latency, loss=loss)
        pred = DelayPredictor(n, delay, model, kf, channel)
    gap_min, h_lo, h_hi, v2v_steps = np.inf, np.inf, -np.inf, 0
    touched = np.zeros(n, dtype=bool)
    first_contact = None
    steps = int(round(end / DT))
    first = 4 if case == "flat" else 1        # headway band: followers not displaced at t = 0
    for k in range(steps):
        xa = np.concatenate(([np.nan], x[:-1]))
        ya = np.concatenate(([np.nan], y[:-1]))
        gap = xa[1:] - x[1:] - LENGTH
        if first_contact is None:       # after a contact, vehicles pass through each other: figures stop
            gap_min = min(gap_min, gap.min())
            h = np.divide(xa[first:] - x[first:], y[first:], out=np.full(n - first, np.inf),
                          where=y[first:] > 0)
            if h.size:
                h_lo, h_hi = min(h_lo, h.min()), max(h_hi, h.max())
        if (gap < 0).any():
            if first_contact is None:
                first_contact = k * DT
            touched[1:] |= gap < 0
        xm, ym, xam, yam = sensor.measure(idx, x, y, xa, ya)
        if pred is not None:
            if channel is not None:
                pred.listen(channel.deliver(k))
            p = pred.predict(idx, xm, ym, xam, yam)
            xm, ym, xam, yam = p.x, p.y, p.x_ahead, p.y_ahead
            v2v_steps += int(np.sum(p.source == SOURCE_V2V))
        vd, dvd = profile(case, xm)
        u = switched_feedback(xm, ym, vd, dvd, T, xam, yam).accel
        a = actuator.apply(idx, u)
        y_new = np.maximum(y + a * DT, 0.0)
        actuator.commit(idx, (y_new - y) / DT)
        if pred is not None:
            a_model = pred.record(idx, u)
            if channel is not None:
                channel.send(k, idx, u, a_model)
        x = x + y_new * DT
        y = y_new
    return {"pairs_touched": int(touched.sum()), "first_contact_s": first_contact, "min_gap_m": gap_min,
            "headway": (h_lo, h_hi), "v2v_share": v2v_steps / (steps * (n - 1))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=10)
    ap.add_argument("--cases", nargs="*", default=["flat", "ramp"], choices=["flat", "ramp"])
    ap.add_argument("--delays", nargs="*", type=float, default=[0.1, 0.2, 0.3])
    ap.add_argument("--comps", nargs="*", default=["none", "radar", "v2v", "v2v-loss"],
                    choices=["none", "radar", "v2v", "v2v-loss"])
    ap.add_argument("--end", type=float, help="[s] default: 120 (flat), 450 (ramp)")
    ap.add_argument("--lag", type=float, default=0.5, help="actuator lag tau [s]")
    ap.add_argument("--model-lag", type=float, help="the predictor's lag tau [s] (default: the true one)")
    ap.add_argument("--gap-noise", type=float, default=0.1, help="[m]")
    ap.add_argument("--speed-noise", type=float, default=0.05, help="[m/s]")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--jerk-psd", type=float, default=1.0, help="filter's predecessor jerk density [m^2/s^5]")
    ap.add_argument("--model-accel-psd", type=float, default=1e-4, help="filter's own-model error [m^2/s^3]")
    ap.add_argument("--rate", type=float, default=10.0, help="V2V message rate [Hz]")
    ap.add_argument("--latency", type=float, default=0.1, help="V2V latency [s]")
    ap.add_argument("--loss", type=float, default=0.2, help="v2v-loss: mean loss rate")
    ap.add_argument("--burst", type=float, default=3.0, help="v2v-loss: mean burst length [messages]")
    args = ap.parse_args(argv)
    if "flat" in args.cases and args.vehicles < 5:
        ap.error("the flat case displaces vehicle 3 and measures vehicles 5..n: --vehicles must be >= 5")
    print(f"n={args.vehicles} T={T} s dt={DT} s lag={args.lag} s limits +2.5/-6 m/s^2 noise gap "
          f"{args.gap_noise} m speed {args.speed_noise} m/s seed {args.seed}; filter jerk_psd={args.jerk_psd} "
          f"model_accel_psd={args.model_accel_psd}; V2V {args.rate} Hz latency {args.latency} s, "
          f"loss {args.loss} burst {args.burst}")
    print(f"{'case':5} {'delay':>5} {'comp':9} {'touched':>7} {'first[s]':>8} {'min gap[m]':>10} "
          f"{'headway band [s]':>18} {'band/T-1':>13} {'v2v':>5}")
    for case in args.cases:
        end = args.end or (120.0 if case == "flat" else 450.0)
        for delay in args.delays:
            for comp in args.comps:
                t0 = time.perf_counter()
                r = run(case, args.vehicles, delay, comp, args, end)
                lo, hi = r["headway"]
                first = "-" if r["first_contact_s"] is None else f"{r['first_contact_s']:.1f}"
                print(f"{case:5} {delay:5.2f} {comp:9} {r['pairs_touched']:7d} {first:>8} {r['min_gap_m']:10.3f} "
                      f"[{lo:7.4f}, {hi:7.4f}] {100 * (lo / T - 1):+6.1f}/{100 * (hi / T - 1):+5.1f}% "
                      f"{r['v2v_share']:5.2f}  ({time.perf_counter() - t0:.1f} s)", flush=True)


if __name__ == "__main__":
    main()
