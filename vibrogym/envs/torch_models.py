"""Differentiable plant models (torch): from a physical parameter to the discrete matrices.

* :func:`zoh`: the exact zero-order-hold discretization of
  :meth:`vibrogym.plants.linear.LinearModel.discretize` with ``torch.linalg.matrix_exp``
  (differentiable with respect to the continuous matrices);
* :func:`inverted_l_discrete`: the inverted-L env's simulation model as a function of the
  tip mass ``m`` (kg, a tensor that may require grad): the finite-element mass matrix
  ``M(m) = M_0 + m (e_x e_x' + e_y e_y')`` (the lumped payload of
  :func:`vibrogym.plants.inverted_l.build_fe`), the generalised eigenproblem
  ``K phi = w^2 M phi`` (Cholesky ``M = L L'`` and ``torch.linalg.eigh`` of ``L^-1 K L^-T``),
  the modal model (:func:`vibrogym.plants.linear.modal_model`'s state order), the static
  correction of the truncated modes, the acquisition filter
  (:func:`vibrogym.plants.linear.filter_outputs`) and :func:`zoh` at the env's ``dt``.

Mass-independent pieces (stiffness, actuator and sensor maps, the filter) come from the
numpy plant code; what depends on the tip mass is recomputed here in torch. The result
equals the env's model (``core.discrete_matrices``) at the same mass to ~1e-12 relative
(``tests/test_gradients_linear.py``) and plugs into the torch backend::

    P = venv.unwrapped.model_parameters()[0]
    P.update(inverted_l_discrete(mass, venv))  # mass: a tensor that requires grad
    venv.unwrapped.detach()                    # rebuild the stacked matrices from P

The eigen-decomposition's gradient needs distinct natural frequencies (true for the frame:
the modes are well separated). Mode signs follow the plant's rule (the largest-magnitude
entry of each mode shape positive), fixed at the current value (they carry no gradient).
Not covered: the limb lengths (they change the mesh) and the beam's physical parameters
(its simulation model is a balanced reduction of a viscoelastic finite-element model,
:func:`vibrogym.plants.beam.simulation_model`): for the beam, gradients reach the discrete
matrices (``model_parameters``) and, through :func:`zoh`, a continuous model.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from vibrogym.envs.inverted_l import SPEC
from vibrogym.errors import ParameterError
from vibrogym.plants import inverted_l as plant


def zoh(A, B, E, dt: float):
    """``(Ad, Bd, Ed)``: ``expm([[A, B, E], [0, 0, 0]] dt)`` blocks (torch, differentiable)."""
    n, m, q = A.shape[0], B.shape[1], E.shape[1]
    top = torch.cat([A, B, E], dim=1)
    big = torch.cat([top, torch.zeros((m + q, n + m + q), dtype=A.dtype, device=A.device)])
    phi = torch.linalg.matrix_exp(big * dt)
    return phi[:n, :n], phi[:n, n : n + m], phi[:n, n + m :]


def _interleave(modal, zeros_first: bool, dim: int):
    """Rows (``dim=0``) or columns (``dim=1``) ``[0, c_1, 0, c_2 ...]`` (or ``[c_1, 0 ...]``)."""
    z = torch.zeros_like(modal)
    pair = (z, modal) if zeros_first else (modal, z)
    stacked = torch.stack(pair, dim=dim + 1)
    shape = list(modal.shape)
    shape[dim] *= 2
    return stacked.reshape(shape)


def inverted_l_discrete(tip_mass, env) -> dict:
    """The inverted-L env's discrete simulation model at ``tip_mass`` (kg, torch scalar).

    ``env``: an inverted-L env (single, vector or torch vector; its limb lengths, modes,
    damping, filter and ``dt`` are used). Returns ``{"Ad", "Bd", "Ed", "C", "D", "F"}`` as
    float64 tensors on ``tip_mass``'s device, in the env's units (V, N, V) and state order
    (see the module docstring for what is differentiated).
    """
    core = env.unwrapped.core
    core = getattr(core, "host", core)
    if getattr(core, "spec", None) is not SPEC:
        raise ParameterError(f"env {env!r} is not the inverted-L env")
    m = torch.as_tensor(tip_mass, dtype=torch.float64)
    dev = m.device
    facts, now = core.design_parameters(), core.oracle_params(0)
    params = replace(
        facts["nominal"],
        vertical_length=now["vertical_length"],
        horizontal_length=now["horizontal_length"],
    )
    fe = plant.build_fe(params)
    r = facts["sim_modes"]

    def t(a):
        return torch.as_tensor(np.asarray(a, dtype=float), device=dev)

    tip = np.zeros(fe.M.shape[0])
    tip[[fe.tip_dof - 1, fe.tip_dof]] = 1.0  # u_x and u_y of the tip node
    M = t(fe.M - params.tip_mass * np.diag(tip)) + m * t(np.diag(tip))
    K = t(fe.K)
    L = torch.linalg.cholesky(M)
    Kt = torch.linalg.solve_triangular(
        L, torch.linalg.solve_triangular(L, K, upper=False).T, upper=False
    )
    w2, V = torch.linalg.eigh((Kt + Kt.T) / 2)
    Phi = torch.linalg.solve_triangular(L.T, V[:, :r], upper=True)
    with torch.no_grad():
        signs = torch.sign(Phi[Phi.abs().argmax(dim=0), torch.arange(r, device=dev)])
    Phi = Phi * signs
    omega = torch.sqrt(w2[:r])
    zeta = params.damping_ratio
    blocks = [
        torch.stack(
            [
                torch.stack([torch.zeros_like(w), torch.ones_like(w)]),
                torch.stack([-w * w, -2 * zeta * w]),
            ]
        )
        for w in omega
    ]
    A = torch.block_diag(*blocks)
    B = _interleave(Phi.T @ t(fe.Ba), True, 0)
    E = _interleave(Phi.T @ t(fe.Bd), True, 0)
    C = _interleave(t(fe.Cs) @ Phi, False, 1)
    BE = torch.cat([B, E], dim=1)
    modal_static = -C @ torch.linalg.solve(A, BE)
    fe_static = t(fe.Cs @ np.linalg.solve(fe.K, np.hstack([fe.Ba, fe.Bd])))
    DF = fe_static - modal_static
    D, F = DF[:, :2], DF[:, 2:]
    if facts["antialias"] is not None:  # filter_outputs: the filters after the plant's state
        filt = facts["antialias"].model()
        p, nf, n = C.shape[0], filt.n_states, A.shape[0]
        eye = np.eye(p)
        Bf, Cf, Af = t(np.kron(eye, filt.B)), t(np.kron(eye, filt.C)), t(np.kron(eye, filt.A))
        A = torch.cat(
            [
                torch.cat([A, torch.zeros((n, p * nf), dtype=A.dtype, device=dev)], 1),
                torch.cat([Bf @ C, Af], 1),
            ]
        )
        B = torch.cat([B, Bf @ D])
        E = torch.cat([E, Bf @ F])
        C = torch.cat([torch.zeros((p, n), dtype=A.dtype, device=dev), Cf], 1)
        D, F = torch.zeros_like(D), torch.zeros_like(F)
    Ad, Bd, Ed = zoh(A, B, E, core.dt)
    return {"Ad": Ad, "Bd": Bd, "Ed": Ed, "C": C, "D": D, "F": F}
