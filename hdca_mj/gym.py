"""The public path of the Gymnasium adapter, `import hdca_mj.gym`; the code lives in
`hdca_mj.adapters.gym`."""
from hdca_mj.adapters.gym import make, register  # noqa: F401

__all__ = ["make", "register"]
