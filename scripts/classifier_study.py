#!/usr/bin/env python3
"""Classifiers tried offline on the quick fleet's features, judged as the verdict judges.

    FEATURES=/tmp/features.jsonl cargo run --release --example fixed_point_fleet > /dev/null
    pip install scikit-learn
    python3 scripts/classifier_study.py /tmp/features.jsonl

For each operating point, each classifier is trained on the population (healthy responses and
untouched rubbing ones as class 0, rubbing responses with at least 0.5% contact as class 1),
its rub and healthy thresholds set from 8-fold cross-validated healthy scores (a normal's 1%
and 5% tails, raised to the scores' own where those are heavier, as the service does), and
the held-out records are read: false alarms and healthy read marginal over the contact-free
records, rubs detected and read marginal over those with at least 2% contact. `unlike_model`
is not modelled here.
"""
import json
import sys
from collections import defaultdict

import numpy as np
from sklearn.ensemble import ExtraTreesClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.neural_network import MLPClassifier
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

FOLDS = 8
TAILS = ((2.326347874, 0.01), (1.644853627, 0.05))  # (z, rate): rub, then healthy threshold
SENSORS = ("7y", "5y")


class Standardised:
    """A scikit-learn classifier on standardised features; its score is its decision value."""

    def __init__(self, make):
        self.make = make

    def fit(self, x, y):
        self.scaler = StandardScaler().fit(x)
        self.model = self.make().fit(self.scaler.transform(x), y)
        return self

    def score(self, x):
        z = self.scaler.transform(x)
        if hasattr(self.model, "decision_function"):
            return self.model.decision_function(z)
        p = np.clip(self.model.predict_proba(z)[:, 1], 1e-3, 1 - 1e-3)
        return np.log(p / (1 - p))


CLASSIFIERS = {
    # The verdict's earlier classifier: ridge 2 on the squared weights (C = 1 / ridge).
    "logistic ridge 2": lambda: LogisticRegression(C=0.5, max_iter=5000),
    # The verdict's classifier (core/src/assessment/kernel.rs): C 3, γ = 1 / features.
    "SVM Gaussian kernel": lambda: SVC(C=3.0, gamma="scale"),
    "MLP 32 units": lambda: MLPClassifier((32,), alpha=1.0, max_iter=3000, random_state=0),
    "extra trees": lambda: ExtraTreesClassifier(300, min_samples_leaf=2, random_state=0),
}


def load(path):
    points = defaultdict(lambda: {"rig": [], "record": []})
    for line in open(path):
        item = json.loads(line)
        points[(item["lp"], item["kappa"])][item["kind"]].append(item)
    return points


def training_rows(rigs, sensor):
    healthy, rubbing = [], []
    for rig in rigs:
        healthy.append((rig["i"], rig["healthy"][sensor]))
        if rig["contact"] == 0.0:
            healthy.append((rig["i"], rig["rubbing"][sensor]))
        if rig["contact"] >= 0.005:
            rubbing.append((rig["i"], rig["rubbing"][sensor]))
    return healthy, rubbing


def threshold(scores, z, rate):
    normal = scores.mean() + z * scores.std(ddof=1)
    ranked = np.sort(scores)[::-1]
    first_over = int(np.floor(rate * len(ranked)))  # the first score whose share passes rate
    return max(normal, ranked[min(first_over, len(ranked) - 1)])


def judge(make, healthy, rubbing):
    hi, hx = np.array([i for i, _ in healthy]), np.array([x for _, x in healthy])
    ri, rx = np.array([i for i, _ in rubbing]), np.array([x for _, x in rubbing])
    cv = []
    for fold in range(FOLDS):
        hk, rk = hi % FOLDS != fold, ri % FOLDS != fold
        x = np.vstack([hx[hk], rx[rk]])
        y = np.r_[np.zeros(hk.sum()), np.ones(rk.sum())]
        cv.extend(Standardised(make).fit(x, y).score(hx[~hk]))
    cv = np.array(cv)
    model = Standardised(make).fit(np.vstack([hx, rx]), np.r_[np.zeros(len(hx)), np.ones(len(rx))])
    return model, [threshold(cv, z, rate) for z, rate in TAILS]


def study(points, name, sensor):
    counts = defaultdict(int)
    for point in points.values():
        model, (rub, healthy_bar) = judge(CLASSIFIERS[name], *training_rows(point["rig"], sensor))
        for record in point["record"]:
            score = model.score(np.array([record["features"][sensor]]))[0]
            kind = "healthy" if record["contact"] == 0.0 else "rub" if record["contact"] >= 0.02 else None
            if kind:
                counts[kind] += 1
                counts[kind, "rub"] += score >= rub
                counts[kind, "marginal"] += healthy_bar <= score < rub
    share = lambda kind, reading: 100.0 * counts[kind, reading] / max(counts[kind], 1)
    print(
        f"{name:22s} {SENSORS[sensor]}: false alarms {share('healthy', 'rub'):4.1f}%, "
        f"healthy read marginal {share('healthy', 'marginal'):4.1f}%; rubs detected "
        f"{share('rub', 'rub'):5.1f}%, read marginal {share('rub', 'marginal'):4.1f}% "
        f"({counts['healthy']} healthy, {counts['rub']} rubs)"
    )


if __name__ == "__main__":
    points = load(sys.argv[1])
    for name in sys.argv[2].split(",") if len(sys.argv) > 2 else CLASSIFIERS:
        for sensor in range(len(SENSORS)):
            study(points, name, sensor)
