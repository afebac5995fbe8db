"""pyins' sine-velocity case (pyins.sim.generate_sine_velocity_motion, the thresholds of its
test_strapdown) navigated by kfjax; used by tests/test_trajectory.py, benchmarks/bench_field.py.

pyins generates its IMU by its own inverse (splines, exact integrals); only the Earth model is
made the same on both sides: pyins' normal gravity (linear in height) and Earth rate
(7.292115e-5 rad/s) are replaced by kfjax's for the generation.  Frames: NED/FRD -> ENU/RFU by
the same axis swap P.  The vertical channel is free (the case climbs 0.2 m/s).
"""
import numpy as np

P = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # NED<->ENU and FRD<->RFU

def run(total_s, sensor_type, dt=1e-2, coning_sculling=True):
    import jax
    import jax.numpy as jnp
    import pyins.earth
    import pyins.sim
    import pyins.transform

    from kfjax.core import earth as _earth
    from kfjax.io.data import increments_from_rates
    from kfjax.nav.strapdown import StrapdownConfig, navigate_jit, static_state
    orig = pyins.earth.gravity
    def kf_gravity(lat, alt):  # the same normal gravity on both sides (pyins: linear in height)
        with jax.enable_x64(True):
            return np.asarray(_earth.normal_gravity(np.deg2rad(np.asarray(lat, float)),
                                                    np.asarray(alt, float)))
    orig_rate = pyins.earth.RATE
    pyins.earth.gravity = kf_gravity
    pyins.earth.RATE = _earth.OMEGA_IE_RAD_PER_S  # pyins: 7.292115e-5 rad/s
    try:
        ref, imu = pyins.sim.generate_sine_velocity_motion(
            dt, total_s, [55, 37, 1500], [5, -3, 0.2], velocity_change_amplitude=1,
            sensor_type=sensor_type)
    finally:
        pyins.earth.gravity = orig
        pyins.earth.RATE = orig_rate
    g = imu[["gyro_x", "gyro_y", "gyro_z"]].to_numpy() @ P.T
    a = imu[["accel_x", "accel_y", "accel_z"]].to_numpy() @ P.T
    if sensor_type == "increment":
        dth, dv = g[1:], a[1:]
    else:
        dth, dv = increments_from_rates(g, dt)[1:], increments_from_rates(a, dt)[1:]
    r0 = ref.iloc[0]
    c_nb = pyins.transform.mat_from_rph(np.array([r0.roll, r0.pitch, r0.heading]))
    c_bn = P @ c_nb @ P
    lat0, lon0, h0 = np.deg2rad(r0.lat), np.deg2rad(r0.lon), float(r0.alt)
    v0 = np.array([r0.VE, r0.VN, -r0.VD])
    with jax.enable_x64(True):
        s0 = static_state(c_bn, lat0, lon0, h0, v0)
        cfg = StrapdownConfig(vertical_channel="free", coning_sculling=coning_sculling)
        _, hist = navigate_jit(jnp.asarray(dth), jnp.asarray(dv), dt, s0, None, None, cfg)
        pos = np.asarray(hist.pos_en_m)
        vel = np.asarray(hist.vel_enu_m_per_s)
        r_m, r_n = (float(x) for x in _earth.radii(lat0))
    # heights by the forward rule, then undo offset_en_m (which uses the current height)
    vu = np.concatenate([[v0[2]], vel[:, 2]])
    h = h0 + np.cumsum(0.5 * (vu[1:] + vu[:-1]) * dt)
    lat = lat0 + pos[:, 1] / (r_m + h)
    lon = lon0 + pos[:, 0] / ((r_n + h) * np.cos(lat0))
    rr = ref.iloc[1:]
    rlat, rlon = np.deg2rad(rr.lat.to_numpy()), np.deg2rad(rr.lon.to_numpy())
    north = (lat - rlat) * (r_m + h)
    east = (lon - rlon) * (r_n + h) * np.cos(rlat)
    ve = vel[:, 0] - rr.VE.to_numpy()
    vn = vel[:, 1] - rr.VN.to_numpy()
    return {"max_east_m": float(np.abs(east).max()), "max_north_m": float(np.abs(north).max()),
            "max_height_m": float(np.abs(h - rr.alt.to_numpy()).max()),
            "max_ve_m_per_s": float(np.abs(ve).max()), "max_vn_m_per_s": float(np.abs(vn).max())}
