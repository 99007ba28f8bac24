#!/usr/bin/env python3
"""Writes the LAS fixtures of the scan reader's tests with laspy (2.7, the reference
Python implementation of the ASPRS LAS specification; LAZ through its lazrs backend),
so that the reader is tested on files another implementation wrote:

- laspy-format7.las: LAS 1.4, point data format 7 (36-byte records with GPS time and
  colour), 40 georeferenced points, millimetre scale;
- laspy-format7.xyz: the same points as laspy reads them back, as text;
- laspy-format0.laz: the same points as LAS 1.2 format 0, LASzip-compressed.

Run: pip install laspy lazrs numpy && python3 crate/core/tests/data/make_las.py
"""
import os

import laspy
import numpy as np

here = os.path.dirname(os.path.abspath(__file__))
rng = np.random.default_rng(11)
n = 40
x = 512000.0 + rng.random(n) * 2
y = 6543000.0 + rng.random(n) * 2
z = 50.0 + rng.random(n) * 6
offsets, scales = np.array([512000.0, 6543000.0, 0.0]), np.array([0.001, 0.001, 0.001])

h = laspy.LasHeader(point_format=7, version="1.4")
h.offsets, h.scales = offsets, scales
las = laspy.LasData(h)
las.x, las.y, las.z = x, y, z
las.intensity = np.arange(n)
las.red = np.arange(n) * 100
las.write(os.path.join(here, "laspy-format7.las"))
back = laspy.read(os.path.join(here, "laspy-format7.las"))
np.savetxt(os.path.join(here, "laspy-format7.xyz"), np.c_[back.x, back.y, back.z], fmt="%.3f")

h0 = laspy.LasHeader(point_format=0, version="1.2")
h0.offsets, h0.scales = offsets, scales
l0 = laspy.LasData(h0)
l0.x, l0.y, l0.z = x, y, z
l0.write(os.path.join(here, "laspy-format0.laz"))
