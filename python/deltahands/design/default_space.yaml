# The default design space of `deltahands design` (docs/design.md).
#
# A parameter is a fixed value, a range {low: L, high: H} (optionally step: S; integers
# for `fingers`), or for `coupling` a list of the patterns to search. Lengths are in mm,
# angles in degrees. Every sampled design is written as a hand TOML and validated by the
# same code as `dh.HandSpec.from_toml`; an invalid one is pruned with its reason counted.
name: default
parameters:
  fingers: {low: 1, high: 6}
  # Angle between neighbouring fingers (the paper's A_d) as a fraction of 360/N degrees:
  # 1 spaces the fingers evenly (the paper's 90 degrees for 4 fingers), below 1 they close
  # up into an arc, leaving a gap (a thumb-like opposition).
  finger_spacing: {low: 0.5, high: 1.0, step: 0.05}
  first_angle_deg: 45          # finger 0's angle around the palm, as the paper's hands
  palm_radius_mm: {low: 20, high: 60}   # the finger base circle (the paper's 35)
  # The Delta geometry of the fingers (the paper's 20, 6, 45 mm; its sweep spans D_b 15
  # to 25 and D_l 35 to 55 mm).
  base_radius_mm: {low: 12, high: 28}
  ee_radius_mm: {low: 4, high: 9}
  link_length_mm: {low: 30, high: 60}
  stroke_mm: {low: 12, high: 26}  # one actuator type for the whole hand (the paper's 20)
  # Which actuators are shared: independent (paper-12), inner (one actuator drives every
  # inner leg: paper-9), outer (each outer actuator drives two neighbouring fingers), both
  # (paper-5), or free (any incidence: each leg picks its own actuator or one of
  # `shared_actuators` shared ones; a leg picking one its finger already uses gets its own).
  coupling: [independent, inner, outer, inner_outer, free]
  shared_actuators: 4
# One geometry for every finger (shared) or one per finger (per_finger: base radius, end
# effector radius and link length of each finger are parameters). The default is shared:
# the grasp metric closes the hand along the `circle` synergy, which needs a fingertip
# radius every finger reaches at one height, and fingers of independently drawn geometries
# rarely have one (such designs are pruned, "`circle` needs a radius every finger
# reaches at one height").
geometry: shared
# Names from `deltahands.design.objectives.OBJECTIVES`; each has its own direction.
objectives: [actuators, force_closure_rate, mean_q, workspace_volume, normal_force]
# Optuna's samplers: nsga2 (NSGA-II) or tpe (multi-objective TPE).
sampler: {name: nsga2, population_size: 40}
