#!/usr/bin/env python3
"""Generate geodesy_reference.csv: WGS84 geodetic -> ECEF and -> local ENU, computed by pymap3d.

pymap3d (https://github.com/geospace-code/pymap3d) is an implementation independent of ours.
Run: pip install pymap3d==3.2.0 && python3 gen_geodesy_reference.py > geodesy_reference.csv
Points are random (fixed seed) within 50 km of each origin, altitudes -100 m .. 2000 m.
"""
import math
import random

import pymap3d

ORIGINS = [
    (34.1054, -118.1382, 120.0),  # a lake in southern California
    (0.0, 0.0, 0.0),              # equator, prime meridian
    (-33.8568, 151.2153, 5.0),    # southern and eastern hemisphere
    (69.6492, 18.9553, 0.0),      # high latitude
    (45.0, 179.9, 10.0),          # across the antimeridian
    (89.5, 45.0, 0.0),            # near the pole
]

rng = random.Random(20261213)
print("origin_lat_deg,origin_lon_deg,origin_alt_m,lat_deg,lon_deg,alt_m,x_m,y_m,z_m,e_m,n_m,u_m")
for lat0, lon0, alt0 in ORIGINS:
    for _ in range(20):
        # a point at a random bearing and distance (<= 50 km), then converted with pymap3d
        rng_e = rng.uniform(-35000.0, 35000.0)
        rng_n = rng.uniform(-35000.0, 35000.0)
        rng_u = rng.uniform(-100.0, 2000.0) - alt0
        lat, lon, alt = pymap3d.enu2geodetic(rng_e, rng_n, rng_u, lat0, lon0, alt0)
        lat, lon, alt = round(lat, 9), round(lon, 9), round(alt, 4)
        if lon > 180.0:
            lon -= 360.0
        if lon <= -180.0:
            lon += 360.0
        x, y, z = pymap3d.geodetic2ecef(lat, lon, alt)
        e, n, u = pymap3d.geodetic2enu(lat, lon, alt, lat0, lon0, alt0)
        print(
            f"{lat0},{lon0},{alt0},{lat:.9f},{lon:.9f},{alt:.4f},"
            f"{x:.4f},{y:.4f},{z:.4f},{e:.4f},{n:.4f},{u:.4f}"
        )
