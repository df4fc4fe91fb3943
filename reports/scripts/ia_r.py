#!/usr/bin/env python3
"""j-IA's pressure-work matrix R_i = tau_i^-1 tau_i^cov (docs/methods.md 7.4) at chosen particles
of a 3D snapshot, and how far each particle's u lies from its adiabat.

    python3 reports/scripts/ia_r.py SNAPSHOT --box 10,10,30 --ids 194324,194319 [--start SNAP0]

SNAPSHOT (and SNAP0, the t = 0 snapshot) are `xtask run` snapshots, .csv or .npz. Standard
library only (no NumPy): the .npz columns are read from their .npy headers. With --start it
also prints u / u_ad, where u_ad = u0 (rho / rho0)^(gamma - 1) is the adiabat through the
particle's t = 0 state: shocks and mixing only raise u above it. The kernel is the quintic
spline with support h (the run default), the sums run over r < h_i, periodic box from 0.
"""
import argparse, array, ast, csv, math, struct, zipfile


def load(path):
    if path.endswith(".npz"):
        cols = {}
        with zipfile.ZipFile(path) as z:
            for name in z.namelist():
                b = z.read(name)
                v1 = b[6] == 1
                hl = struct.unpack("<H", b[8:10])[0] if v1 else struct.unpack("<I", b[8:12])[0]
                off = 10 if v1 else 12
                hdr = ast.literal_eval(b[off:off + hl].decode("latin1"))
                code = {"<f8": "d", "<i8": "q", "<u8": "Q", "<u4": "I", "<i4": "i", "|u1": "B"}
                a = array.array(code[hdr["descr"]])
                a.frombytes(b[off + hl:])
                cols[name[:-4]] = a
        return cols
    with open(path) as f:
        rows = list(csv.reader(f))
    return {n: [float(r[k]) for r in rows[1:]] for k, n in enumerate(rows[0])}


def w(q):
    p = lambda t: t if t > 0 else 0.0
    a, b, c = p(1 - q), p(2 / 3 - q), p(1 / 3 - q)
    return a**5 - 6 * b**5 + 15 * c**5


def inv3(m):
    (a, b, c), (d, e, f), (g, h, k) = m
    det = a * (e * k - f * h) - b * (d * k - f * g) + c * (d * h - e * g)
    adj = [[e * k - f * h, c * h - b * k, b * f - c * e],
           [f * g - d * k, a * k - c * g, c * d - a * f],
           [d * h - e * g, b * g - a * h, a * e - b * d]]
    return [[x / det for x in row] for row in adj]


def eigenvalues(m):
    """Real spectrum of a 3x3 matrix similar to a symmetric one (tau^-1 tau^cov)."""
    tr = m[0][0] + m[1][1] + m[2][2]
    c2 = sum(m[i][i] * m[j][j] - m[i][j] * m[j][i] for i in range(3) for j in range(i + 1, 3))
    det = (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
           - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
           + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))
    p = c2 - tr * tr / 3
    q = -2 * tr**3 / 27 + tr * c2 / 3 - det
    if p >= 0:
        return [tr / 3] * 3
    r = 2 * math.sqrt(-p / 3)
    phi = math.acos(max(-1.0, min(1.0, 3 * q / (p * r)))) / 3
    return sorted(tr / 3 + r * math.cos(phi - 2 * math.pi * k / 3) for k in range(3))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("snapshot")
    ap.add_argument("--box", required=True, help="box lengths Lx,Ly,Lz (blob: 10,10,30)")
    ap.add_argument("--ids", required=True, help="particle indices, comma separated")
    ap.add_argument("--start", help="the run's t = 0 snapshot, for u / u_ad")
    ap.add_argument("--gamma", type=float, default=5.0 / 3.0)
    a = ap.parse_args()
    box = [float(x) for x in a.box.split(",")]
    s = load(a.snapshot)
    s0 = load(a.start) if a.start else None
    x, y, z, m, rho, h = (s[k] for k in ("x", "y", "z", "m", "rho", "h"))
    sigma = 2187.0 / (40.0 * math.pi)
    for i in (int(t) for t in a.ids.split(",")):
        tau = [[0.0] * 3 for _ in range(3)]
        cov = [[0.0] * 3 for _ in range(3)]
        count, lo, hi = 0, math.inf, 0.0
        for j in range(len(x)):
            if j == i:
                continue
            d = [x[j] - x[i], y[j] - y[i], z[j] - z[i]]
            for k in range(3):
                d[k] -= box[k] * round(d[k] / box[k])
            r = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
            if r >= h[i]:
                continue
            wij = sigma / h[i] ** 3 * w(r / h[i])
            count, lo, hi = count + 1, min(lo, rho[j]), max(hi, rho[j])
            for p in range(3):
                for q in range(3):
                    tau[p][q] += m[j] / rho[j] * d[p] * d[q] * wij
                    cov[p][q] += m[j] / rho[i] * d[p] * d[q] * wij
        inv = inv3(tau)
        big_r = [[sum(inv[p][k] * cov[k][q] for k in range(3)) for q in range(3)]
                 for p in range(3)]
        ev = ", ".join(f"{e:.3f}" for e in eigenvalues(big_r))
        line = (f"particle {i}: x = ({x[i]:.3f}, {y[i]:.3f}, {z[i]:.3f}), rho {rho[i]:.4g}, "
                f"u {s['u'][i]:.4g}; {count} neighbours with rho in [{lo:.3g}, {hi:.3g}]; "
                f"R eigenvalues {ev}")
        if s0:
            u_ad = s0["u"][i] * (rho[i] / s0["rho"][i]) ** (a.gamma - 1.0)
            line += f"; u / u_ad = {s['u'][i] / u_ad:.3f}"
        print(line)


if __name__ == "__main__":
    main()
