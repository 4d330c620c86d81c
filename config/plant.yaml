# The physical robot behind the testbed's simulated slides (crossstrip_ros.plant.PlantParameters).
# SI units. These defaults reproduce the paper's experiment through the whole stack: tip error
# 3.6 mm mean, 8.5 mm worst, largest (with the out-of-plane motion) at q2 = 20 mm; and
# calibrate brings the open-loop in-plane error from 3.5 mm to 0.8 mm (the paper: 3.6, 7.2).
# A lab can tune them to its own robot; unknown names are an error.
length: 0.078                   # centreline L at q1 = 0 (m)
strip_offset: 0.0046            # effective d of the strips (m); the sheath's inner diameter is 0.004
length_change: 0.35             # centreline L + length_change * q1
q1_offset: 0.0002               # slide zero vs the straight robot (m)
q2_offset: -0.0008              # slide zero vs the disc (m)
# Friction at the crossover disc: section 2's share of the inserted strip lags its ideal
# (l2 / L) q1 through play operators of these thresholds (m) and weights (Prandtl-Ishlinskii).
friction_thresholds: [0.000015, 0.000035, 0.000065]
friction_weights: [0.4, 0.35, 0.25]
disc_drag_threshold: 0.0004     # the disc drags strip with it: a play on q2 (m) ...
disc_drag: 0.03                 # ... adding this much section-2 share per metre of lag
contact_loss: 0.4               # curvature lost where the strips leave the wall at the disc
contact_length: 0.004           # over which it recovers (m)
base_rotation: 0.04             # base turned in the bending plane (rad, +z toward +x)
base_tilt: 0.002                # and tilted out of it (rad, +z toward +y)
out_of_plane: 0.06              # out-of-plane bending per in-plane curvature at q2 = 20 mm
out_of_plane_decay: 0.011       # m of q2 over which it falls by a factor e
