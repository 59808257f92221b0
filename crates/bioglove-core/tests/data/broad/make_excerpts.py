"""Builds the BROAD excerpts in this folder and prints the reference figures the tests assert.

Run once, by hand (the tests do not need Python):

    python3 make_excerpts.py BROAD_DIR

BROAD_DIR holds the BROAD developer files (`<trial>.csv.gz`, `reference_outputs/`). Needs numpy and
the PyPI packages `ahrs` (0.4.0 was used) and `vqf` (2.1.2). The reference numbers come from this
script's own numpy metric and from those packages' filters: nothing here shares code with the Rust
side.
"""
import csv
import gzip
import math
import sys

import numpy as np
from ahrs.filters import Madgwick, Mahony
from vqf import VQF

TRIAL = "02_undisturbed_slow_rotation_B"
METRIC_STEP = 20        # keep every 20th row of the VQF comparison
BLOCK = 13              # 285.714 Hz / 13 = 21.978 Hz
BLOCKS = 2400           # first 2400 blocks (109 s: 40 s rest, then movement)
TS_NATIVE = 7.0 / 2000.0


def read_rows(path):
    with gzip.open(path, "rt", newline="") as f:
        r = csv.reader(f)
        header = next(r)
        return header, [row for row in r]


def metric(q_est, q_ref):
    """BROAD error (deg) per row: total, heading, inclination; q arrays (N, 4) wxyz."""
    e = q_est / np.linalg.norm(q_est, axis=1, keepdims=True)
    r = q_ref / np.linalg.norm(q_ref, axis=1, keepdims=True)
    # d = e * conj(r)
    w1, x1, y1, z1 = e.T
    w2, x2, y2, z2 = r.T
    x2, y2, z2 = -x2, -y2, -z2
    dw = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    dz = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
    tot = 2 * np.arccos(np.minimum(1, np.abs(dw)))
    head = 2 * np.arctan(np.abs(dz / dw))
    incl = 2 * np.arccos(np.minimum(1, np.sqrt(dw ** 2 + dz ** 2)))
    return np.degrees(np.stack([tot, head, incl], axis=1))


def rmse(err, scored):
    return np.sqrt(np.mean(err[scored] ** 2, axis=0))


def triad(acc, mag, frame):
    """Sensor -> earth quaternion (wxyz) from one reading, gravity primary."""
    up = acc / np.linalg.norm(acc)
    m = mag / np.linalg.norm(mag)
    west = np.cross(up, m)
    west /= np.linalg.norm(west)
    north = np.cross(west, up)
    if frame == "NWU":
        rows = [north, west, up]
    else:  # ENU: east = -west
        rows = [-west, north, up]
    R = np.array(rows)
    # rotation matrix -> quaternion (Shepperd)
    t = np.trace(R)
    if t > 0:
        s = math.sqrt(t + 1.0) * 2
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k]) * 2
        q = [0.0] * 4
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q)


def qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def main(broad):
    # 1. Metric excerpt: every METRIC_STEP-th row of trial 02 with the VQF 9D output, text as is.
    header, rows = read_rows(f"{broad}/{TRIAL}.csv.gz")
    col = {n: i for i, n in enumerate(header)}
    _, vqf = read_rows(f"{broad}/reference_outputs/{TRIAL}.vqf9d_output.csv.gz")
    assert len(vqf) == len(rows)
    with open("02_vqf9d_metric_excerpt.csv", "w") as f:
        f.write("movement,ref_qw,ref_qx,ref_qy,ref_qz,est_qw,est_qx,est_qy,est_qz\n")
        for i in range(0, len(rows), METRIC_STEP):
            r = rows[i]
            ref = [r[col[c]] for c in ("qw", "qx", "qy", "qz")]
            f.write(",".join([r[col["movement"]]] + ref + vqf[i][1:5]) + "\n")
    # Independent metric on the excerpt as written.
    data = np.genfromtxt("02_vqf9d_metric_excerpt.csv", delimiter=",", skip_header=1)
    ref, est, mov = data[:, 1:5], data[:, 5:9], data[:, 0]
    scored = (mov == 1) & ~np.isnan(ref).any(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        err = metric(est, np.nan_to_num(ref, nan=1.0))
    print("metric excerpt rows", len(data), "scored", int(scored.sum()),
          "rmse total/heading/incl %.6f %.6f %.6f" % tuple(rmse(err, scored)))

    # 2. 22 Hz block excerpt of trial 02.
    num = np.array([[float(x) for x in r] for r in rows])
    n_blocks = len(num) // BLOCK
    out = []
    for j in range(min(BLOCKS, n_blocks)):
        b = num[BLOCK * j: BLOCK * j + BLOCK]
        last = b[-1]
        out.append(list(b[:, 1:10].mean(axis=0)) + list(last[10:14]) + [last[14]])
    out = np.array(out)
    with open("02_22hz_blocks_excerpt.csv", "w") as f:
        f.write("acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z,mag_x,mag_y,mag_z,qw,qx,qy,qz,movement\n")
        for row in out:
            f.write(",".join("%.10g" % v if not math.isnan(v) else "nan" for v in row[:13])
                    + ",%d\n" % int(row[13]))
    blocks = np.genfromtxt("02_22hz_blocks_excerpt.csv", delimiter=",", skip_header=1)
    acc, gyr, mag = blocks[:, 0:3], blocks[:, 3:6], blocks[:, 6:9]
    ref, mov = blocks[:, 9:13], blocks[:, 13]
    scored = (mov == 1) & ~np.isnan(ref).any(axis=1)
    ts = BLOCK * TS_NATIVE
    q_nwu_to_enu = np.array([math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])

    mad = Madgwick(gain=0.106, Dt=ts)
    q = triad(acc[0], mag[0], "NWU")
    est = [qmul(q_nwu_to_enu, q)]
    for k in range(1, len(blocks)):
        q = mad.updateMARG(q, gyr=gyr[k], acc=acc[k], mag=mag[k], dt=ts)
        est.append(qmul(q_nwu_to_enu, q))
    err = metric(np.array(est), np.nan_to_num(ref, nan=1.0))
    print("22 Hz excerpt blocks", len(blocks), "scored", int(scored.sum()))
    print("  madgwick beta=0.106 total/heading/incl %.6f %.6f %.6f" % tuple(rmse(err, scored)))

    mah = Mahony(k_P=1.0, k_I=0.3, Dt=ts)
    q = triad(acc[0], mag[0], "ENU")
    est = [q]
    for k in range(1, len(blocks)):
        q = mah.updateMARG(q, gyr=gyr[k], acc=acc[k], mag=mag[k], dt=ts)
        est.append(q)
    err = metric(np.array(est), np.nan_to_num(ref, nan=1.0))
    print("  mahony kp=1 ki=0.3 total/heading/incl %.6f %.6f %.6f" % tuple(rmse(err, scored)))

    # VQF 9D with default parameters, as behind BROAD's VQF figures: its own initialisation, every
    # block (row 0 included) an update, output already ENU.
    out = VQF(ts).updateBatch(np.ascontiguousarray(gyr), np.ascontiguousarray(acc),
                              np.ascontiguousarray(mag))
    err = metric(out["quat9D"], np.nan_to_num(ref, nan=1.0))
    print("  vqf 9D default total/heading/incl %.6f %.6f %.6f" % tuple(rmse(err, scored)))


if __name__ == "__main__":
    main(sys.argv[1])
