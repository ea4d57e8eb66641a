"""Exercise 7 (lesson 06): the pressure Poisson equation, Eq. (8).

You may use your own number_density (ex03_density), weight (ex01_weight) and laplacian
(ex05_laplacian).  Solve the linear system with numpy.linalg.solve.

Check your work with:  pytest tests/grading --student=lessons/exercises
"""
import numpy as np


def pressure(pos, dt, rho, beta, re_n, n0_n, re_lap, n0_lap, lam, gamma=1.0):
    """Eq. (8) at the positions ``pos`` (the provisional positions r*).

    1. Compute n_i, the number density at ``pos`` with the radius re_n (exercise 3).
    2. A particle with n_i < beta * n0_n (strictly less) is on the free surface:
       its pressure is P_i = 0 (Dirichlet boundary condition).  Every other particle is
       an inner particle, and its pressure P_i is an unknown.
    3. For every inner particle i write one row of Eq. (8), with the Laplacian of Eq. (6):

           (2d/(lam n0_lap)) * sum over j != i with r_ij < re_lap of (P_j - P_i) w(r_ij)
               = -gamma * (rho / dt^2) * (n_i - n0_n) / n0_n

       (d = 2, w with the radius re_lap).  The sum runs over EVERY neighbour j, inner or
       surface; a surface neighbour has P_j = 0, so it adds to the diagonal coefficient of
       row i but brings no unknown.
    4. Solve the system (one unknown per inner particle) with numpy.linalg.solve.

    This is Eq. (8) exactly as in the paper: there are no walls (every particle is fluid),
    no compressibility term, and negative pressures are left as they are (the full
    simulation step clips them afterwards).  The grader's inputs always have a surface
    particle within reach of every inner particle, so the system is never singular.

    Parameters
    ----------
    pos : (N, 2) array of positions r* [m]
    dt : float, the time step [s];  rho : float, the density [kg/m^3]
    beta : float, the surface threshold (0.97)
    re_n, n0_n : the number-density radius (2.1 l0) [m] and its n0 (Eq. (4))
    re_lap, n0_lap, lam : the Laplacian's radius (3.1 l0) [m], its n0 and lambda0 [m^2]
    gamma : float, the relaxation factor of the source term (1 = the paper's Eq. (8))

    Returns
    -------
    P, a (N,) array [Pa], exactly 0 on the surface particles.
    """
    raise NotImplementedError("Exercise 7: write the pressure Poisson equation (8)")
