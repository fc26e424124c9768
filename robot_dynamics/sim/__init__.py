"""A MuJoCo-simulated robot in the loop with the inverse_dynamics node: the only part of the project that imports
mujoco (`pip install robot_dynamics[sim]`). `robot-dynamics sim` runs it; see the README, "Closed loop in simulation".
"""
