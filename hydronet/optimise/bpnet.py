"""The source paper's BP network surrogate, trained plainly or from L-TIWOA initial weights.

Network (paper section 4.2.2 and its complexity note: 4 inputs, 16 hidden, 3 outputs):

    h = act(X W1 + b1)          act = tanh (default) or the logistic sigmoid
    y = h W2 + b2               linear output

with inputs and outputs min-max normalised to [-1, 1] over the training set
(``surrogate.MinMaxScaler``). For d inputs, H hidden and m outputs the network has
K = d*H + H + H*m + m parameters (4-16-3: 131), packed in one vector as
[W1 (d x H, row-major), b1, W2 (H x m, row-major), b2].

Training ("BP"): full-batch L-BFGS (scipy ``L-BFGS-B``) on

    J(w) = mean over samples and outputs of (y - y_true)^2 + l2 * sum of squared weights

(biases are not penalised), with the exact back-propagated gradient, capped at
``max_iter`` iterations. The L2 penalty and the iteration cap are the regularisation; there
is no early-stopping split, because 50 samples are too few to hold a fifth back.
``BPNetwork`` starts from Glorot/Xavier-uniform weights, U(+-sqrt(6/(fan_in+fan_out))),
and zero biases, and may keep the best (lowest J) of ``restarts`` starts.

``LTIWOABPNetwork`` first searches the initial weights and biases with the L-TIWOA
optimiser (paper eq. 43-51; ``hydronet.optimise.algorithms.ltiwoa``) minimising the
training MSE within +-``bound``, then refines them with the same L-BFGS training.
"""

from __future__ import annotations

import numpy as np

from hydronet.errors import InputError
from hydronet.optimise.surrogate import Surrogate


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * z))


class BPShape:
    """Sizes of a d-H-m network and the packing of its parameter vector(s)."""

    def __init__(self, d: int, hidden: int, m: int, activation: str = "tanh"):
        if activation not in ("tanh", "sigmoid"):
            raise InputError(f"BP network activation must be 'tanh' or 'sigmoid', "
                             f"got {activation!r}")
        if int(hidden) < 1:
            raise InputError(f"BP network needs at least 1 hidden neuron, got {hidden}")
        self.d, self.h, self.m, self.activation = int(d), int(hidden), int(m), activation
        self.size = self.d * self.h + self.h + self.h * self.m + self.m
        cuts = np.cumsum([self.d * self.h, self.h, self.h * self.m])
        self.cuts = [int(c) for c in cuts]
        self.mask = self.weight_mask()

    def unpack(self, P: np.ndarray):
        """W1 (p,d,H), b1 (p,H), W2 (p,H,m), b2 (p,m) of parameter rows P (p, K)."""
        c1, c2, c3 = self.cuts
        p = P.shape[0]
        return (P[:, :c1].reshape(p, self.d, self.h), P[:, c1:c2],
                P[:, c2:c3].reshape(p, self.h, self.m), P[:, c3:])

    def weight_mask(self) -> np.ndarray:
        """1 for weights, 0 for biases, over the parameter vector."""
        c1, c2, c3 = self.cuts
        mask = np.zeros(self.size)
        mask[:c1] = 1.0
        mask[c2:c3] = 1.0
        return mask

    def hidden(self, X: np.ndarray, P: np.ndarray):
        """Hidden activations (p, n, H) and the unpacked parameters."""
        W1, b1, W2, b2 = self.unpack(P)
        z = np.einsum("nd,pdh->pnh", X, W1) + b1[:, None, :]
        act = np.tanh(z) if self.activation == "tanh" else _sigmoid(z)
        return act, (W1, b1, W2, b2)

    def forward(self, X: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Outputs (p, n, m) of networks P (p, K) on normalised inputs X (n, d)."""
        act, (_, _, W2, b2) = self.hidden(X, P)
        return np.einsum("pnh,phm->pnm", act, W2) + b2[:, None, :]

    def mse(self, X: np.ndarray, Y: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Training MSE (mean over samples and outputs) of every row of P: shape (p,)."""
        err = self.forward(X, P) - Y[None]
        return np.mean(err * err, axis=(1, 2))

    def loss_and_grad(self, w: np.ndarray, X: np.ndarray, Y: np.ndarray, l2: float):
        """J(w) and dJ/dw for one parameter vector w (K,) - back-propagation."""
        act, (W1, _, W2, _) = self.hidden(X, w[None])
        act, W1, W2 = act[0], W1[0], W2[0]
        err = act @ W2 + w[self.cuts[2]:] - Y
        n_terms = err.size
        mask = self.mask
        loss = float(np.sum(err * err) / n_terms + l2 * np.sum(mask * w * w))
        d_out = 2.0 * err / n_terms                       # dJ/dy (n, m)
        g_W2 = act.T @ d_out
        g_b2 = d_out.sum(axis=0)
        d_act = d_out @ W2.T                              # (n, H)
        slope = 1.0 - act * act if self.activation == "tanh" else act * (1.0 - act)
        d_z = d_act * slope
        g_W1 = X.T @ d_z
        g_b1 = d_z.sum(axis=0)
        grad = np.concatenate([g_W1.ravel(), g_b1, g_W2.ravel(), g_b2])
        return loss, grad + 2.0 * l2 * mask * w

    def xavier(self, rng: np.random.Generator) -> np.ndarray:
        """Glorot-uniform weights, zero biases, as one parameter vector."""
        a1 = np.sqrt(6.0 / (self.d + self.h))
        a2 = np.sqrt(6.0 / (self.h + self.m))
        return np.concatenate([rng.uniform(-a1, a1, self.d * self.h), np.zeros(self.h),
                               rng.uniform(-a2, a2, self.h * self.m), np.zeros(self.m)])


class BPNetwork(Surrogate):
    """The paper's BP network (default 4-16-3 for 4 inputs, 3 outputs), L-BFGS-trained.

    Parameters
    ----------
    hidden : hidden neurons (paper: 16).
    activation : "tanh" (default) or "sigmoid" hidden layer; the output is linear.
    l2 : weight-decay coefficient on the normalised-data MSE (biases not penalised).
    max_iter : L-BFGS iteration cap.
    restarts : independent Xavier starts; the one with the lowest final J is kept.
    seed : seed of the initial weights.
    """

    name = "BP"

    def __init__(self, hidden: int = 16, activation: str = "tanh", l2: float = 1e-4,
                 max_iter: int = 1000, restarts: int = 1, seed: int | None = 0):
        if l2 < 0 or max_iter < 1 or restarts < 1:
            raise InputError("BP network needs l2 >= 0, max_iter >= 1 and restarts >= 1")
        self.hidden, self.activation, self.l2 = hidden, activation, l2
        self.max_iter, self.restarts, self.seed = max_iter, restarts, seed

    def _train(self, w0: np.ndarray, Xn: np.ndarray, Yn: np.ndarray):
        """L-BFGS from w0; returns (w, J)."""
        # deferred: heavy optional import (scipy.optimize)
        from scipy.optimize import minimize

        res = minimize(self.shape.loss_and_grad, w0, args=(Xn, Yn, self.l2), jac=True,
                       method="L-BFGS-B",
                       options={"maxiter": self.max_iter, "gtol": 1e-9, "ftol": 1e-12})
        return res.x, float(res.fun)

    def _starts(self, Xn: np.ndarray, Yn: np.ndarray) -> list[np.ndarray]:
        """Initial parameter vectors: Xavier-uniform draws."""
        rng = np.random.default_rng(self.seed)
        return [self.shape.xavier(rng) for _ in range(self.restarts)]

    def _fit(self, Xn, Yn):
        self.shape = BPShape(Xn.shape[1], self.hidden, Yn.shape[1], self.activation)
        self.initial_mse = []
        self.starts = self._starts(Xn, Yn)      # kept for diagnostics
        best = None
        for w0 in self.starts:
            self.initial_mse.append(float(self.shape.mse(Xn, Yn, w0[None])[0]))
            w, loss = self._train(w0, Xn, Yn)
            if best is None or loss < best[1]:
                best = (w, loss)
        self.weights, self.loss = best
        self.training_mse = float(self.shape.mse(Xn, Yn, self.weights[None])[0])

    def _predict(self, Xn):
        return self.shape.forward(Xn, self.weights[None])[0]


class BPLossProblem:
    """The BP training MSE as a pymoo Problem over the K parameters, vectorised.

    Built lazily (``problem()``) so that this module imports without pymoo's cost.
    """

    def __init__(self, shape: BPShape, Xn: np.ndarray, Yn: np.ndarray, bound: float):
        self.shape, self.Xn, self.Yn, self.bound = shape, Xn, Yn, bound

    def problem(self):
        # deferred: heavy optional import (pymoo)
        from pymoo.core.problem import Problem

        outer = self

        class _Loss(Problem):
            def __init__(self):
                super().__init__(n_var=outer.shape.size, n_obj=1,
                                 xl=-outer.bound, xu=outer.bound)

            def _evaluate(self, x, out, *args, **kwargs):
                out["F"] = outer.shape.mse(outer.Xn, outer.Yn, np.atleast_2d(x))[:, None]

        return _Loss()


class LTIWOABPNetwork(BPNetwork):
    """BP network whose initial weights and biases come from L-TIWOA, then L-BFGS.

    Parameters (besides BPNetwork's)
    ----------
    pop_size : L-TIWOA population (whales).
    n_evals : L-TIWOA budget, in network evaluations on the training set.
    bound : the search box of every weight and bias, [-bound, bound] (default 1, the
        usual WOA-BP box; on the 4-16-3 valve-like case a box of +-2 left the best of 3000
        whales worse than the all-zero network, +-0.5 and +-1 about 3x better).
    """

    name = "L-TIWOA-BP"

    def __init__(self, hidden: int = 16, activation: str = "tanh", l2: float = 1e-4,
                 max_iter: int = 1000, pop_size: int = 30, n_evals: int = 3000,
                 bound: float = 1.0, seed: int | None = 0):
        super().__init__(hidden, activation, l2, max_iter, 1, seed)
        if pop_size < 2 or n_evals < pop_size or bound <= 0:
            raise InputError("L-TIWOA-BP needs pop_size >= 2, n_evals >= pop_size, bound > 0")
        self.pop_size, self.n_evals, self.bound = pop_size, n_evals, bound

    def _starts(self, Xn, Yn):
        # deferred: heavy optional import (pymoo; ltiwoa imports it too)
        from pymoo.optimize import minimize

        from hydronet.optimise.algorithms.ltiwoa import LTIWOA

        problem = BPLossProblem(self.shape, Xn, Yn, self.bound).problem()
        res = minimize(problem, LTIWOA(pop_size=self.pop_size), ("n_evals", self.n_evals),
                       seed=self.seed, verbose=False)
        X = np.atleast_2d(np.asarray(res.X, float))
        F = np.atleast_2d(np.asarray(res.F, float)).reshape(X.shape[0], -1)
        self.search_mse = float(F[:, 0].min())
        self.search_evals = int(res.algorithm.evaluator.n_eval)
        return [X[int(np.argmin(F[:, 0]))].copy()]
