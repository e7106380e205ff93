"""Closed forms of stabkit.analysis.describing, derived with sympy (generated file, do not edit).

Regenerate with ``python -m stabkit.analysis.describing`` after changing
``derive_closed_forms``.
"""
from numpy import arcsin, cos, pi, sin, sqrt  # noqa: F401 (the printed names)


def step_b1(u, h):
    """2*h*sqrt(1 - u**2)/pi"""
    return 2*h*sqrt(1 - u**2)/pi


def step_mean(u, h):
    """-h*asin(u)/pi + h/2"""
    return -h*arcsin(u)/pi + (1/2)*h


def sat(x):
    """2*(x*sqrt(1 - x**2) + asin(x))/pi"""
    return 2*(x*sqrt(1 - x**2) + arcsin(x))/pi


def hyst_b1(M, x):
    """4*M*sqrt(1 - x**2)/pi"""
    return 4*M*sqrt(1 - x**2)/pi


def hyst_a1(M, x):
    """-4*M*x/pi"""
    return -4*M*x/pi


def brake_a(phi):
    """2*phi*cos(phi)/pi"""
    return 2*phi*cos(phi)/pi


def brake_c(phi):
    """2*(phi*sin(phi) + cos(phi))/pi"""
    return 2*(phi*sin(phi) + cos(phi))/pi
