# The true vehicle of the paper's Table 1 -- the ideal plant the paper simulates.
# Thrust and torque are applied exactly and instantly (no motors, no limits): use SimVehicle.command_torque.
name: paper_table1
description: >-
  Quadrotor of the paper's Table 1 (m = 3.5 kg, I = 0.045 kg m^2 on every axis, g = 9.8 m/s^2),
  as the paper simulates it: ideal actuation, no drag, no ground.
mass_kg: 3.5                         # Table 1: vehicle mass m
inertia_kg_m2: [0.045, 0.045, 0.045] # Table 1: diagonal inertia Ixx = Iyy = Izz, body FRD
gravity_m_s2: 9.8                    # Table 1 uses g = 9.8 (not the standard 9.80665)
drag_n_s_m: [0.0, 0.0, 0.0]          # the paper's model has no drag term
ground_z_m: null                     # no ground: the paper's trajectories start in free space
physics_hz: 1000                     # 1 kHz fixed-step RK4, the rate the controller runs at in the paper scenario
motors: null                         # ideal plant (the paper applies T and M directly)
rate_loop: null                      # no autopilot rate loop: the controller outputs torque
