"""System models p̂: deep (autoregressive) mixture density networks (Kégl et al. 2021)."""
from gne.models.mdn import DARMDN, DMDN, MDNConfig, MDNModel
from gne.models.mixture import mixture_nll

__all__ = ["DARMDN", "DMDN", "MDNConfig", "MDNModel", "mixture_nll"]
