# A non-zero integral gain: certified as a PD law, with a warning (tests/check.rs).
umn_controller:
  ros__parameters:
    joints: [joint1, joint3]
    gains:
      joint1: {p: 315.0, d: 35.0, i: 5.0, i_clamp_max: 2.0, i_clamp_min: -2.0, antiwindup: true}
      joint3: {p: 111.0, d: 13.1, ff_velocity_scale: 1.0}
