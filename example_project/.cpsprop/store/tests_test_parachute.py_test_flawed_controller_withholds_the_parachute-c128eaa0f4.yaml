# pytest-cpsprop counterexample store: review and commit it.
version: 1
nodeid: tests/test_parachute.py::test_flawed_controller_withholds_the_parachute
entries:
- key: 807a92479a12
  property: always((battery < battery_critical and altitude > 1.0) implies eventually[0:2](deployed >
    0.5))
  kind: confirmed
  status: failing
  config:
    battery_critical: 0.09375
    battery_low: 0.25
    battery0: 0.125
    capacity_mah: 3000.0
    cruise_alt: 5.0
    waypoint_dist: 50.0
    min_deploy_alt: 6.0
    max_deploy_alt: 40.0
    wind_speed: 0.0
    wind_dir: 0.0
    chute_delay: 0.5
    patched: false
    start_airborne: true
    fence_radius: 300.0
    fence_alt: 120.0
  surrogate_robustness: -0.02186748360882884
  full_verdict: confirmed
  full_robustness: -0.02335104232960962
  found: '2026-12-14T01:33:26+00:00'
  last_checked: '2026-12-14T01:33:26+00:00'
