# The SCARA paper's Figure 6 (Bruzzone & Nodehi 2022): ICE and ISE over the Cartesian gain grid
# (d_xyz, hd_xyz) of the paper's motion, each point one episode of the classical controller (KD at
# hd_xyz = 0, KDHD elsewhere, as fo_envs.envs.scara.reproduce.ice_ise_maps does, whose points are
# trials of the same runner, fo_envs.core.parallel.run_trials), metrics sampled
# at every physics step. The grid is reproduce's: d_xyz = linspace(2000, 6000, 5) N s/m, hd_xyz =
# linspace(0, 17000, 5) N s^1/2/m (25 trials, about 1.3 s each here). The iso-ICE line (eq. 20) and
# Figure 7 are computed from this map (fo_envs.envs.scara.reproduce.iso_ice_line).
#   fo-envs sweep sweeps/scara_gain_maps.yaml --out runs/sweeps/scara_fig6
# Each row's metrics hold ice and ise; its sweep.params the grid point.
name: scara_fig6_gain_maps
env_id: fo_envs/ScaraTracking-v0
env_kwargs: {metrics_every_substep: true, max_tracking_error: 1.0}
grid:
  d_xyz: [2000.0, 3000.0, 4000.0, 5000.0, 6000.0]
points:
  - {controller: kd, hd_xyz: 0.0}
  - {controller: kdhd, hd_xyz: 4250.0}
  - {controller: kdhd, hd_xyz: 8500.0}
  - {controller: kdhd, hd_xyz: 12750.0}
  - {controller: kdhd, hd_xyz: 17000.0}
episodes: 1
seed: 0
