"""Cross-task linear probes of domain information (paper Appendix C.3).

A logistic regression (scikit-learn, features standardised on the training set, L2 whose
inverse strength is chosen by cross-validation on the training set, lbfgs and unshuffled
folds: deterministic) predicts a domain label — viewpoint bin,
lighting setting, noise setting — from a latent. *Cross-task*: it is fit on the samples of
one task group and tested on the other's (Task-L -> Task-R and Task-R -> Task-L), so task
content that happens to go with a label cannot help it. Accuracy is reported beside the
chance reference, the majority-class share of the test set. Accuracy near chance means
the domain factor is not linearly accessible in the latent (the aim of DILL).
"""

from __future__ import annotations

import warnings
from typing import Iterable, Sequence

import numpy as np

from dill_cli.errors import DataError

DIRECTIONS: tuple[tuple[str, str], ...] = (("L", "R"), ("R", "L"))
DEFAULT_CS: tuple[float, ...] = (0.01, 0.1, 1.0, 10.0, 100.0)


def chance_accuracy(y_test: np.ndarray) -> float:
    """The majority-class share of ``y_test`` (what always answering one class scores at best)."""
    y_test = np.asarray(y_test)
    return float(np.unique(y_test, return_counts=True)[1].max() / len(y_test))


def probe_accuracy(x_train: np.ndarray, y_train: np.ndarray, x_test: np.ndarray, y_test: np.ndarray,
                   cs: Sequence[float] = DEFAULT_CS, auc: bool = False) -> dict:
    """Test accuracy of a logistic regression fit on (x_train, y_train), the chance reference and
    the inverse L2 strength used: the best of ``cs`` by stratified k-fold cross-validation (log
    loss) on the training set, k = min(3, the rarest class's count) — or ``cs``'s middle value
    when there is one value or too few samples (k < 2).

    ``auc``: also the test set's ROC AUC of the read-out's score (two classes only; NaN
    otherwise). It does not depend on the read-out's threshold, so beside the accuracy it tells
    a direction that carries to the test set but is shifted along itself from one that does not."""
    from sklearn.linear_model import LogisticRegression, LogisticRegressionCV
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler
    from threadpoolctl import threadpool_limits  # a scikit-learn dependency

    if len(x_train) == 0 or len(x_test) == 0:
        raise DataError("a linear probe needs training and test samples in both task groups")
    y_train, y_test = np.asarray(y_train), np.asarray(y_test)
    classes, counts = np.unique(y_train, return_counts=True)
    cs = sorted(float(c) for c in cs)
    folds = min(3, int(counts.min()))
    c = cs[len(cs) // 2]
    score = None
    if len(classes) < 2:  # nothing to learn: the one class seen is the prediction
        predicted = np.full(len(y_test), classes[0])
    else:
        if len(cs) > 1 and folds >= 2:
            head = LogisticRegressionCV(Cs=cs, cv=folds, scoring="neg_log_loss", max_iter=5000)
        else:
            head = LogisticRegression(C=c, max_iter=5000)
        model = make_pipeline(StandardScaler(), head)
        # one BLAS thread: the problems are tiny, and on a shared machine more threads make
        # lbfgs ~10x slower; scikit-learn's API-transition and convergence warnings are noise here
        with warnings.catch_warnings(), threadpool_limits(1):
            warnings.simplefilter("ignore")
            model.fit(np.asarray(x_train, np.float64), y_train)
            predicted = model.predict(np.asarray(x_test, np.float64))
            if auc and len(classes) == 2:
                score = model.decision_function(np.asarray(x_test, np.float64))
        if isinstance(head, LogisticRegressionCV):
            c = float(np.ravel(head.C_)[0])
    out = {"accuracy": float(np.mean(predicted == y_test)), "chance": chance_accuracy(y_test), "C": c,
           "train": int(len(x_train)), "test": int(len(x_test))}
    if auc:
        from sklearn.metrics import roc_auc_score

        both = score is not None and len(np.unique(y_test)) == 2
        out["auc"] = float(roc_auc_score(y_test == classes[1], score)) if both else float("nan")
    return out


def cross_task_probe(x: np.ndarray, y: np.ndarray, groups: np.ndarray, cs: Sequence[float] = DEFAULT_CS) -> dict:
    """Probe accuracy fit on one task group and tested on the other, both ways, and their means.

    ``x`` (N, dim) latents, ``y`` (N,) integer labels, ``groups`` (N,) ``"L"`` / ``"R"``."""
    x, y, groups = np.asarray(x), np.asarray(y), np.asarray(groups)
    out: dict = {}
    for train, test in DIRECTIONS:
        tr, te = groups == train, groups == test
        out[f"{train}_to_{test}"] = probe_accuracy(x[tr], y[tr], x[te], y[te], cs)
    runs = [out[f"{a}_to_{b}"] for a, b in DIRECTIONS]
    out["accuracy"] = float(np.mean([r["accuracy"] for r in runs]))
    out["chance"] = float(np.mean([r["chance"] for r in runs]))
    out["above_chance"] = out["accuracy"] - out["chance"]
    out["num_classes"] = int(len(np.unique(y)))
    return out


def mean_probe(probes: Iterable[dict]) -> dict:
    """Mean accuracy and mean chance over several probes (the paper's single summary number)."""
    probes = list(probes)
    acc = float(np.mean([p["accuracy"] for p in probes]))
    chance = float(np.mean([p["chance"] for p in probes]))
    return {"accuracy": acc, "chance": chance, "above_chance": acc - chance}
