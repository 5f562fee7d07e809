"""Python-side benchmarks (benchmarks/README.md): the C++ field through the bindings, our torch model (forward,
training step) and, as the baseline, a re-implementation of the reference method (the paper's public code,
written here from its description, not copied):

  an MLP 6-512-512-6 tanh, a bounded flow of 5 Euler steps u <- u + dt alpha(u) psi(u), and the flow Jacobian
  by autograd: the input is repeated d times, pushed through the flow, and one backward pass with the identity
  as grad_outputs gives the d rows of J_F; then z_dot = -kappa D J_F^-1 F(u) as in our model.

Every timing: warm-up, then per-call samples on two clocks (wall: perf_counter_ns; CPU: thread_time_ns with one
torch thread, process_time_ns otherwise), medians and p99 over the samples. torch runs with 1 intra-op thread
unless a row says otherwise.

Usage: python benchmarks/bench_python.py OUT.json [--quick]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np
import torch
from torch import nn

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "python"))
sys.path.insert(0, HERE)

import liesvf._core as core  # noqa: E402
from liesvf.field.chart import chart_differential  # noqa: E402
from liesvf.lie import torch as lt  # noqa: E402

import make_fields  # noqa: E402

FIELDS = os.environ.get("LIESVF_BENCH_FIELDS", os.path.join(ROOT, "build", "bench", "fields"))


# ------------------------------------------------------------------------------------------------------------
# timing
def measure(fn, *, min_time=0.3, min_samples=20, max_samples=5000, warmup=3, cpu_clock=time.thread_time_ns):
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    start = time.perf_counter()
    while (len(wall) < min_samples or time.perf_counter() - start < min_time) and len(wall) < max_samples:
        c0, t0 = cpu_clock(), time.perf_counter_ns()
        fn()
        t1, c1 = time.perf_counter_ns(), cpu_clock()
        wall.append(t1 - t0)
        cpu.append(c1 - c0)
    w, c = np.sort(np.array(wall, float)), np.sort(np.array(cpu, float))
    q = lambda v, p: float(v[min(len(v) - 1, int(round(p * (len(v) - 1))))])  # noqa: E731
    return {"p50_ns": q(w, 0.5), "p99_ns": q(w, 0.99), "cpu_p50_ns": q(c, 0.5), "cpu_p99_ns": q(c, 0.99),
            "samples": len(w)}


# ------------------------------------------------------------------------------------------------------------
# poses inside the domain (as bench_common.hpp: half the box, half the angle range)
def poses_se3(n: int, seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    w = axis * rng.uniform(0, 0.5 * math.pi, size=(n, 1))
    x = np.tile(np.eye(4), (n, 1, 1))
    x[:, :3, :3] = lt.so3_exp(torch.as_tensor(w)).numpy()
    x[:, :3, 3] = rng.uniform(-0.5, 0.5, size=(n, 3))
    return x


# ------------------------------------------------------------------------------------------------------------
# the reference method (re-implemented from its description)
class ReferenceFlow(nn.Module):
    """u -> F(u): K Euler steps of h = alpha(u) s (N(u) - N(0)), N an MLP d-H-...-H-d with tanh.

    Weights are plain nn.Linear (the reference normalises them spectrally during training; at evaluation that
    is a fixed rescaling, which costs nothing here: done once in __init__).
    """

    def __init__(self, d=6, hidden=512, layers=2, steps=5, npos=3, seed=0):
        super().__init__()
        g = torch.Generator().manual_seed(seed)
        sizes = [d] + [hidden] * layers + [d]
        self.lin = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))
        with torch.no_grad():
            for lin in self.lin:
                w = torch.randn(lin.weight.shape, generator=g)
                lin.weight.copy_(w / torch.linalg.matrix_norm(w, ord=2))
                lin.bias.normal_(0.0, 0.1, generator=g)
        self.steps, self.dt, self.npos, self.d = steps, 1.0 / steps, npos, d
        self.s = 0.45 / (self.dt * 2 * npos)

    def mlp(self, u):
        for lin in self.lin[:-1]:
            u = torch.tanh(lin(u))
        return self.lin[-1](u)

    def alpha(self, u):
        up, ur = u[..., : self.npos], u[..., self.npos:]
        return torch.relu(1 - up * up).prod(-1, keepdim=True) * torch.relu(1 - (ur * ur).sum(-1, keepdim=True))

    def forward(self, u):
        n0 = self.mlp(torch.zeros(1, self.d, dtype=u.dtype))
        for _ in range(self.steps):
            u = u + self.dt * self.alpha(u) * self.s * (self.mlp(u) - n0)
        return u


def _skew(w):
    z = torch.zeros_like(w[..., 0])
    return torch.stack([torch.stack([z, -w[..., 2], w[..., 1]], -1), torch.stack([w[..., 2], z, -w[..., 0]], -1),
                        torch.stack([-w[..., 1], w[..., 0], z], -1)], -2)


def _so3_log(R):
    c = ((R.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1, 1)
    t = torch.acos(c)
    a = torch.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
    return a * (t / (2 * torch.sin(t).clamp_min(1e-12)))[..., None]


def _so3_left_jacobian(w):
    t = w.norm(dim=-1).clamp_min(1e-12)[..., None, None]
    W = _skew(w)
    eye = torch.eye(3, dtype=w.dtype)
    return eye + (1 - torch.cos(t)) / t**2 * W + (t - torch.sin(t)) / t**3 * (W @ W)


def reference_velocity(model: ReferenceFlow, x: torch.Tensor, kappa=1.0, bounds=1.0) -> torch.Tensor:
    """Velocities [B, 6] at poses [B, 4, 4] (target identity) by the reference method: per pose, the input
    repeated d times through the flow, one backward pass with grad_outputs = I for J_F."""
    d = model.d
    B = x.shape[0]
    D = torch.tensor([bounds] * 3 + [math.pi] * 3, dtype=x.dtype)
    z = torch.cat([x[:, :3, 3], _so3_log(x[:, :3, :3])], -1)
    u = (z / D).detach()
    u_rep = u.repeat_interleave(d, 0).requires_grad_(True)        # [B d, d]
    f = model(u_rep)                                               # [B d, d]
    eye = torch.eye(d, dtype=x.dtype).repeat(B, 1)                 # row i of each block selects output i
    (grad,) = torch.autograd.grad(f, u_rep, grad_outputs=eye)      # row i of block b: d f_i / d u at pose b
    J = grad.reshape(B, d, d)
    F = f.detach().reshape(B, d, d)[:, 0]
    u_dot = -kappa * torch.linalg.solve(J, F.unsqueeze(-1)).squeeze(-1)
    zd = u_dot * D
    v = zd[:, :3]
    w = (_so3_left_jacobian(z[:, 3:]) @ zd[:, 3:, None])[..., 0]
    return torch.cat([v, w], -1)


def reference_flops(d, hidden, layers, steps):
    """Multiply-add flops of the reference's evaluation of one pose: forward on d copies + the backward pass
    (input gradients only: W^T g per layer, the same size as the forward)."""
    per = 2 * (d * hidden + (layers - 1) * hidden * hidden + hidden * d)
    return 2 * d * steps * per


# ------------------------------------------------------------------------------------------------------------
def bench(args):
    torch.set_num_threads(1)
    quick = args.quick
    mt = 0.1 if quick else 0.4
    res = {"torch": torch.__version__, "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
           "rows": []}
    rows = res["rows"]

    def add(**kw):
        rows.append(kw)
        print(json.dumps(kw), flush=True)

    X = poses_se3(4096)

    # --- loading a field (once each: the paper model's certificate SVD takes seconds) ------------------------
    for name in ("se3_default", "se3_paper"):
        path = os.path.join(FIELDS, name + ".safetensors")
        c0, t0 = time.process_time_ns(), time.perf_counter_ns()
        core.VectorField.load(path)
        t1, c1 = time.perf_counter_ns(), time.process_time_ns()
        add(kind="load", field=name, p50_ns=float(t1 - t0), p99_ns=float(t1 - t0), cpu_p50_ns=float(c1 - c0),
            cpu_p99_ns=float(c1 - c0), samples=1)

    # --- the C++ field through the bindings, and our torch model on the same file ----------------------------
    for name in ("se3_default", "se3_paper"):
        f = core.VectorField.load(os.path.join(FIELDS, name + ".safetensors"))
        x1 = X[0].copy()
        add(kind="bindings_single", field=name, **measure(lambda: f(x1), min_time=mt))
        model = _torch_model(name)
        xt = torch.as_tensor(X[:64])
        with torch.no_grad():
            err = float((model(xt).numpy() - f.evaluate(X[:64], threads=1)).__abs__().max())
        add(kind="check_torch_vs_cpp", field=name, max_abs_diff=err)
        sizes = [1, 4, 16, 64, 256, 1024, 4096] if name == "se3_default" else [1, 4, 16, 64, 256]
        if quick:
            sizes = sizes[:4]
        for b in sizes:
            xb = X[:b].copy()
            for th in (1, 2):
                add(kind="bindings_batch", field=name, batch=b, threads=th,
                    **measure(lambda: f.evaluate(xb, threads=th), min_time=mt, min_samples=5,
                              cpu_clock=time.process_time_ns))
            xtb = torch.as_tensor(xb)
            with torch.no_grad():
                add(kind="torch_forward", field=name, dtype="float64", batch=b, threads=1,
                    **measure(lambda: model(xtb), min_time=mt, min_samples=5))
            m32 = _torch_model(name).float()
            xtb32 = xtb.float()
            with torch.no_grad():
                add(kind="torch_forward", field=name, dtype="float32", batch=b, threads=1,
                    **measure(lambda: m32(xtb32), min_time=mt, min_samples=5))

    # --- training step of our torch model (float32, train mode: power-iteration spectral norm), default size ---
    for name in ("se3_default", "se3_paper"):
        model = _torch_model(name).float().train()
        opt = torch.optim.AdamW(model.parameters(), lr=1e-3)
        for b in ([16, 64, 256, 1024] if not quick else [16, 64]):
            z = model.chart(torch.as_tensor(X[:b])).detach()
            a = chart_differential("SE3", z.double(), model._target).float()
            v = torch.randn(b, 6)

            def step():
                opt.zero_grad(set_to_none=True)
                pred = (a @ model.chart_velocity(z).unsqueeze(-1)).squeeze(-1)
                loss = ((pred - v) ** 2).mean()
                loss.backward()
                opt.step()

            add(kind="torch_train_step", field=name, dtype="float32", batch=b, threads=1,
                **measure(step, min_time=mt, min_samples=5))

    # --- the reference method: paper size, single pose and batches, float32 (torch's default) and float64 ------
    for dtype in (torch.float32, torch.float64):
        ref = ReferenceFlow(hidden=512, layers=2, steps=5).to(dtype)
        for b in ([1, 4, 16, 64, 256] if not quick else [1, 16]):
            xb = torch.as_tensor(X[:b]).to(dtype)
            add(kind="reference", field="se3_paper", dtype=str(dtype).split(".")[-1], batch=b, threads=1,
                flops_per_pose=reference_flops(6, 512, 2, 5),
                **measure(lambda: reference_velocity(ref, xb), min_time=mt, min_samples=5))

    # --- torch with 2 intra-op threads (one pass, the pool is not resized in between) ---------------------------
    torch.set_num_threads(2)
    for name in ("se3_default", "se3_paper"):
        model = _torch_model(name)
        for b in ([1, 16, 256, 4096] if name == "se3_default" else [1, 16, 256])[: 2 if quick else None]:
            xtb = torch.as_tensor(X[:b])
            with torch.no_grad():
                add(kind="torch_forward", field=name, dtype="float64", batch=b, threads=2,
                    **measure(lambda: model(xtb), min_time=mt, min_samples=5, cpu_clock=time.process_time_ns))
    torch.set_num_threads(1)

    # --- width sweep (L = 2, K = 10): bindings single pose, our torch forward B = 1, the reference method ------
    for w in make_fields.WIDTHS:
        name = f"se3_w{w}_l2_k10"
        f = core.VectorField.load(os.path.join(FIELDS, name + ".safetensors"))
        x1 = X[0].copy()
        add(kind="bindings_single", field=name, hidden=w, **measure(lambda: f(x1), min_time=mt))
        model = _torch_model(name)
        xt = torch.as_tensor(X[:1])
        with torch.no_grad():
            add(kind="torch_forward", field=name, hidden=w, dtype="float64", batch=1, threads=1,
                **measure(lambda: model(xt), min_time=mt))
        ref = ReferenceFlow(hidden=w, layers=2, steps=10)
        add(kind="reference", field=name, hidden=w, dtype="float32", batch=1, threads=1,
            flops_per_pose=reference_flops(6, w, 2, 10),
            **measure(lambda: reference_velocity(ref, xt.float()), min_time=mt))
    return res


def _torch_model(name):
    specs = make_fields.field_specs()
    seed = sorted(specs).index(name)
    group, cfg = specs[name]
    return make_fields.make(group, cfg, seed)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--quick", action="store_true", help="fewer sizes, shorter timings (a smoke run)")
    args = ap.parse_args()
    import warnings

    warnings.filterwarnings("ignore")
    res = bench(args)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(res, f, indent=1)


if __name__ == "__main__":
    main()
