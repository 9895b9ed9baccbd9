"""Who drives the platoon: the paper's law or one of SUMO's own car-following models.

``[controller] model`` names one entry of :data:`SUMO_MODELS` or ``"paper"``.
Every model drives the same platoon (length, initial state, route); a model
with a desired time headway gets ``tau = T`` (``[platoon] time_headway``).

What differs from the paper's law, on purpose and for every SUMO model:

* SUMO's models follow the lane speed limits as they are: a step from
  20 to 10 m/s at the zone's first edge (and netconvert's own speed on the
  junction lane in between), not the Lipschitz ramp v_d(x) of the paper.
  Errors are still logged against the same v_d(x), so the comparison
  measures how far each model is from the paper's target.
* SUMO's ``tau`` is a gap from the rear bumper ahead, kept on top of
  ``minGap`` (SUMO's default 2.5 m, the standstill buffer its models are
  built around); the paper's T*v is front to front.  At equal tau = T a SUMO
  model's equilibrium front-to-front headway is about T + (length + minGap)/v.
* Randomness is off (Krauss ``sigma = 0``, EIDM's driver errors 0,
  ``speedDev = 0``) so that runs are reproducible and the comparison is
  between the control laws, not the noise.

Plexe's cruise control ``CC`` ships inside SUMO (``carFollowModel="CC"``)
and needs no Veins: its controller is chosen with ``vehicle.setParameter``
(``carFollowModel.ccac``).  Here it runs as Plexe's ACC (``ccac = 1``) with
the ACC headway ``ccaht = T``; Plexe's CACC keeps a constant *distance*
and needs a platoon leader's data fed every step, so it has no T to compare.
The CC ignores lane limits (its cruise speed ``ccds`` is a parameter), so the
controller copies each vehicle's current lane limit into ``ccds``: the same
step drop as the other SUMO models.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from ...control.safety import VTYPE_ACCEL_LIMIT
from ...scenario.schema import PlatoonTable

#: HBEFA 4.2 passenger car, petrol, Euro 4 (SUMO's default class since 1.23),
#: set explicitly on every platoon vehicle so fuel and CO2 are comparable.
EMISSION_CLASS = "HBEFA4/PC_petrol_Euro-4"

#: Shared by every SUMO model: SUMO's default standstill gap [m] and
#: passenger-car acceleration limits [m/s^2], no speed deviation.
_COMMON = {"minGap": 2.5, "accel": 2.6, "decel": 4.5, "emergencyDecel": 9.0,
           "speedFactor": 1.0, "speedDev": 0.0}


@dataclass(frozen=True)
class SumoModel:
    """One of SUMO's car-following models as a platoon controller."""

    name: str                    # the ``[controller] model`` value
    car_follow_model: str        # SUMO's ``carFollowModel`` attribute
    doc: str
    attributes: dict = field(default_factory=dict)   # further vType attributes
    headway_attribute: str | None = "tau"            # vType attribute that gets T
    parameters: dict = field(default_factory=dict)   # vehicle.setParameter at attach
    headway_parameter: str | None = None             # setParameter key that gets T
    cruise_parameter: str | None = None              # setParameter key that gets the lane limit

    def vtype(self, pl: PlatoonTable, action_step_length: float | None = None) -> dict:
        """vType attributes for this model driving platoon ``pl`` (deciding every ``action_step_length`` [s])."""
        attrs = {"carFollowModel": self.car_follow_model, "length": pl.vehicle_length}
        attrs |= _COMMON | self.attributes
        if self.headway_attribute:
            attrs[self.headway_attribute] = pl.time_headway
        if action_step_length is not None:
            attrs["actionStepLength"] = action_step_length
        attrs["emissionClass"] = EMISSION_CLASS
        return attrs

    def vehicle_parameters(self, pl: PlatoonTable) -> dict:
        """``setParameter`` keys and values set on every member of platoon ``pl`` when the run starts."""
        params = dict(self.parameters)
        if self.headway_parameter:
            params[self.headway_parameter] = pl.time_headway
        return params


SUMO_MODELS: dict[str, SumoModel] = {m.name: m for m in [
    SumoModel("krauss", "Krauss", "SUMO's default: the safe speed of Krauss (1998), sigma = 0",
              {"sigma": 0.0}),
    SumoModel("idm", "IDM", "Intelligent Driver Model (Treiber et al. 2000)"),
    SumoModel("eidm", "EIDM", "Extended IDM (Salles et al. 2020), driver errors off",
              {"sigmaleader": 0.0, "sigmagap": 0.0, "sigmaerror": 0.0}),
    SumoModel("acc", "ACC", "SUMO's ACC (Milanes and Shladover 2014): speed, gap-closing, gap control"),
    SumoModel("cacc", "CACC", "SUMO's CACC (Milanes and Shladover 2014), every member CACC-equipped"),
    SumoModel("cc", "CC", "Plexe's cruise control run as its ACC (ccac = 1, ccaht = T), cruise speed = lane limit",
              {"lanesCount": 1}, headway_attribute="tau",
              parameters={"carFollowModel.ccac": 1}, headway_parameter="carFollowModel.ccaht",
              cruise_parameter="carFollowModel.ccds"),
]}

#: Every model name, the paper's first: the order of a comparison.  The schema's ``[controller] model``
#: accepts :data:`sumo_platoon.scenario.schema.MODELS`; a test checks that both name the same models.
ALL_MODELS = ["paper", *SUMO_MODELS]


#: [m/s] the paper vType's maxSpeed, unless the scenario asks for more (:func:`vtype_max_speed`).
PAPER_MAX_SPEED = 100.0
#: [m/s] SUMO's own maxSpeed of a passenger car (200 km/h), which SUMO's models keep unless the scenario asks for more.
SUMO_PASSENGER_MAX_SPEED = 55.55


def vtype_max_speed(model: str, top_speed: float) -> float | None:
    """The vType's maxSpeed [m/s] for a scenario whose highest speed is ``top_speed`` (None: SUMO's default).

    SUMO refuses to insert a vehicle faster than its vType's maxSpeed and caps
    it there.  The paper's law gets 100 m/s, or twice the scenario's top speed
    where that is more (room for the law's transients); SUMO's models keep
    SUMO's default unless the scenario's speeds exceed it.
    """
    if model == "paper":
        return max(PAPER_MAX_SPEED, 2.0 * top_speed)
    return float(top_speed) if top_speed > SUMO_PASSENGER_MAX_SPEED else None


def paper_vtype(pl: PlatoonTable, max_speed: float = PAPER_MAX_SPEED) -> dict:
    """vType attributes for platoon vehicles under the paper's law.

    SUMO's car-following model is overridden by setSpeed every step; its
    limits are set wide so that nothing of SUMO's clamps the command.  A
    user's law is bounded by them (:data:`~sumo_platoon.control.safety.VTYPE_ACCEL_LIMIT`).
    """
    a = VTYPE_ACCEL_LIMIT
    return {"length": pl.vehicle_length, "minGap": 0.0, "accel": a, "decel": a,
            "emergencyDecel": a, "maxSpeed": max_speed, "speedFactor": 1.0, "speedDev": 0.0, "sigma": 0.0}


def vtype_attributes(model: str, pl: PlatoonTable, action_step_length: float | None = None,
                     top_speed: float = 0.0, speed_ratio: float = 1.0) -> dict:
    """vType attributes of platoon ``pl`` driven by ``model`` (a SUMO model deciding every ``action_step_length``)
    in a scenario whose highest speed is ``top_speed``.

    ``speed_ratio`` is the largest initial speed over the limit of the lane it
    starts on: SUMO inserts no vehicle faster than limit * speedFactor, so the
    paper's vType (whose speedFactor means nothing else under speed mode 0)
    gets a speedFactor above it.
    """
    max_speed = vtype_max_speed(model, top_speed)
    if model == "paper":
        attrs = paper_vtype(pl, max_speed) | {"emissionClass": EMISSION_CLASS}
        if speed_ratio > 1.0:
            attrs["speedFactor"] = round(1.01 * speed_ratio, 6)
        return attrs
    attrs = SUMO_MODELS[model].vtype(pl, action_step_length)
    return attrs if max_speed is None else attrs | {"maxSpeed": max_speed}
