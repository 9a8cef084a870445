# A phone fixed ahead of the rear axle in a car whose rear tyres slip in turns, everything else ideal (fixes on
# time, 20 Hz IMU): the drives on which the lever-arm filter's estimate is scored (docs/conventions.md "Lever arm").
# Each run seed draws its own lever arm and slip (scenario.json "sampled"); keys not given keep the defaults of
# scenarios/default.yaml (10-minute drive with turns, phone-grade sensors, a uniformly random mount).
#
#   phonenav montecarlo --scenario scenarios/lever_arm.yaml --runs 50 --seed 1 --config configs/lever-arm.yaml

truth_rate_hz: 20.0
lever_arm_x_range_m: [0.5, 2.5]         # forward of the rear-axle centre, m (cup holder to dashboard)
lever_arm_y_range_m: [-0.4, 0.4]        # right of the centre line, m
lever_arm_z_range_m: [-0.8, -0.1]       # down (negative: above the rear-axle centre), m
side_slip_range_deg_per_g: [2.0, 6.0]   # rear-axle slip angle per g of lateral acceleration, deg/g
