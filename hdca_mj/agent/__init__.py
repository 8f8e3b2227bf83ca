"""The HDCA agent: NumPy and a few compiled per-tick kernels (numba), no MuJoCo. Cognition,
automaton, deliberation, navigation."""
from hdca_mj.agent.agent import HDCAAgent
from hdca_mj.agent.domain import AgentKind, Coefficients, Domain, DomainError, load_domain

__all__ = ["HDCAAgent", "AgentKind", "Coefficients", "Domain", "DomainError", "load_domain"]
