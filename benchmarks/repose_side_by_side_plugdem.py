import sys, time, json
import plugdem
from plugdem.experiments.repose import Repose
model = None if sys.argv[1] == "edem" else sys.argv[1]
t0 = time.perf_counter()
exp = Repose(method="lifting_cylinder", n_particles=10000, cylinder_radius=0.015, lift_speed=0.05,
             rolling_model=model, max_rest_time_s=float(sys.argv[2]), rest_ke_ratio=1e-6)
res = exp.run({}, seed=0)
out = {"model": sys.argv[1], "angle_deg": res["angle_of_repose_deg"], "sd_deg": res["angle_of_repose_sd_deg"],
       "height_mm": res["pile_height_mm"], "wall_s": time.perf_counter() - t0,
       "prep_cached": res.info["prep"].get("from_cache"), "rest": res.info["rest"],
       "test_time_s": res.info["test_time_s"], "lost": res.info["particles_lost_off_tray"],
       "sectors": res.info["sector_angles_deg"]}
print(json.dumps(out, default=str))
