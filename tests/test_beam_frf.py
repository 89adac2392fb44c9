"""Eq. 24 modal FRF against a direct frequency-domain solution of the FE equations (all modes kept)."""

import numpy as np
import pytest

from warpdamp.beam.frf import modal_frf, peak_accelerance
from warpdamp.beam.sandwich import SandwichBeamModes, SandwichSection, assemble


def small_beam():
    sec = SandwichSection.from_layers(0.08, 0.0005, 0.0254, 2800, 72e9, 32, 0.89e8)
    ne = 12
    m = SandwichBeamModes(sec, 0.85, n_elements=ne, n_modes=2 * ne, zeta=0.02)
    return sec, m


def test_modal_sum_equals_direct_fe_solution():
    sec, m = small_beam()
    K, M = assemble(m.y_nodes, sec)
    # modal damping matrix C = M Phi diag(2 zeta omega) Phi^T M (Phi mass normalised, free DOFs)
    phi = np.zeros((K.shape[0], m.n_modes))
    phi[0::2] = m.w_nodes[1:]
    phi[1::2] = m.theta_nodes[1:]
    C = M @ phi @ np.diag(2 * m.zeta * m.omega) @ phi.T @ M
    r_node, e_node = len(m.y_nodes) - 1, 4  # tip, and node 4
    f = np.array([10.0, 44.0, 100.0, 252.0, 700.0])
    Hd = []
    for fk in f:
        w = 2 * np.pi * fk
        F = np.zeros(K.shape[0])
        F[2 * (e_node - 1)] = 1.0
        x = np.linalg.solve(K - w**2 * M + 1j * w * C, F)
        Hd.append(x[2 * (r_node - 1)])
    Hd = np.array(Hd)
    y_r, y_e = m.y_nodes[r_node], m.y_nodes[e_node]
    np.testing.assert_allclose(modal_frf(m, f, y_r, y_e, "receptance"), Hd, rtol=1e-8)
    w = 2 * np.pi * f
    np.testing.assert_allclose(modal_frf(m, f, y_r, y_e, "mobility"), 1j * w * Hd, rtol=1e-8)
    np.testing.assert_allclose(modal_frf(m, f, y_r, y_e, "accelerance"), -(w**2) * Hd, rtol=1e-8)
    # reciprocity and shapes (n_resp, n_drive, n_freq)
    H2 = modal_frf(m, f, [y_r, y_e], [y_e, y_r])
    assert H2.shape == (2, 2, len(f))
    np.testing.assert_allclose(H2[0, 0], H2[1, 1], rtol=1e-12)


def test_peak_accelerance_is_eq25():
    sec, m = small_beam()
    m1 = m.truncated(1)
    fine = np.linspace(0.9, 1.1, 20001) * m1.frequency_hz[0]
    # single mode: max |A| = |psi_r psi_e| / (2 m zeta sqrt(1 - zeta^2)) (at omega_n / sqrt(1 - 2 zeta^2))
    z = m1.zeta[0]
    expected = abs(m1.shape([0.85])[0, 0] * m1.shape([0.275])[0, 0]) / (2 * z * np.sqrt(1 - z**2))
    np.testing.assert_allclose(np.abs(modal_frf(m1, fine, 0.85, 0.275)).max(), expected, rtol=1e-6)
    np.testing.assert_allclose(peak_accelerance(m1, 0.85, 0.275)[0], expected * np.sqrt(1 - z**2), rtol=1e-12)


def test_bad_kind():
    _, m = small_beam()
    with pytest.raises(ValueError):
        modal_frf(m, [1.0], 0.1, 0.2, "inertance")
