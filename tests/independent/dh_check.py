"""Forward kinematics of a robot file by an independent implementation (plain Python).

Usage: dh_check.py ROBOT.toml CASES.json
CASES.json: a list of {"q": [rad...], "position": [mm x3], "rotation": [[3x3]]} as the
project computed them (flange frame in the base frame). Each link is
Rz(theta + q) Tz(d) Tx(a) Rx(alpha) Ry(beta), the robot file's convention, written out
here element by element. Prints {"cases": N, "position_m": worst distance in metres,
"rotation": worst element difference}.
"""
import json
import math
import sys
import tomllib


def link(alpha, a, d, theta, beta, q):
    t = theta + q
    ct, st = math.cos(t), math.sin(t)
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    # Rz(t) Tz(d) Tx(a) Rx(alpha), then Ry(beta) on the right.
    m = [
        [ct, -st * ca, st * sa, a * ct],
        [st, ct * ca, -ct * sa, a * st],
        [0.0, sa, ca, d],
        [0.0, 0.0, 0.0, 1.0],
    ]
    ry = [[cb, 0.0, sb, 0.0], [0.0, 1.0, 0.0, 0.0], [-sb, 0.0, cb, 0.0], [0.0, 0.0, 0.0, 1.0]]
    return matmul(m, ry)


def matmul(x, y):
    return [[sum(x[i][k] * y[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def main():
    with open(sys.argv[1], "rb") as f:
        robot = tomllib.load(f)
    with open(sys.argv[2], encoding="utf-8") as f:
        cases = json.load(f)
    worst_p, worst_r = 0.0, 0.0
    for case in cases:
        t = [[float(i == j) for j in range(4)] for i in range(4)]
        for j, q in zip(robot["joint"], case["q"]):
            t = matmul(t, link(math.radians(j["alpha_deg"]), j["a_mm"], j["d_mm"],
                               math.radians(j["theta_deg"]), math.radians(j.get("beta_deg", 0.0)), q))
        p = case["position"]
        worst_p = max(worst_p, math.dist([t[i][3] for i in range(3)], p) / 1000.0)
        r = case["rotation"]
        worst_r = max(worst_r, max(abs(t[i][j] - r[i][j]) for i in range(3) for j in range(3)))
    print(json.dumps({"cases": len(cases), "position_m": worst_p, "rotation": worst_r}))


if __name__ == "__main__":
    main()
