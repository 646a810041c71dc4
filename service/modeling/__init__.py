"""The cable model (paper III-C, III-D): ``fit_cable`` on a cloud, ``ModelingNode`` on the bus
(``service.modeling.node``). See README.md in this folder."""

from service.modeling.model import CableFit, fit_cable, to_json, to_message

__all__ = ["CableFit", "fit_cable", "to_json", "to_message"]
