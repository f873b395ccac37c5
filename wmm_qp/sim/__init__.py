"""The simulated robot (MuJoCo) behind the interface a real robot's driver has (read,
command), plus what only a simulator gives (step, truth); the realism knobs, the forces on
the handle, and the kinematic and replay plants.

plant = make_plant(task)            # or make_plant(robot=..., q0=..., plant_cfg=..., ...)
plant.reset(q0); r = plant.read(); plant.command(u); plant.step(); plant.truth()
"""

from wmm_qp.lazy import lazy

__getattr__, __all__ = lazy(
    __name__,
    {
        "FrictionParams": "wmm_qp.robot.friction",
        "Plant": "wmm_qp.sim.plant",
        "PlantTruth": "wmm_qp.sim.plant",
        "RobotDriver": "wmm_qp.robot.interface",
        "SensorReading": "wmm_qp.robot.interface",
        "PlantConfig": "wmm_qp.sim.config",
        "RealismConfig": "wmm_qp.sim.config",
        "ForceSchedule": "wmm_qp.sim.forces",
        "ForceSegment": "wmm_qp.sim.forces",
        "MujocoPlant": "wmm_qp.sim.mujoco_plant",
        "KinematicPlant": "wmm_qp.sim.kinematic",
        "ReplayPlant": "wmm_qp.sim.replay",
        "make_plant": "wmm_qp.sim.factory",
    },
)
