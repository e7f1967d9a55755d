"""The SUMO networks of ``config/networks.yaml``: description, layout, generation, building.

* :mod:`.spec`: the description (:class:`NetworkSpec`) and :func:`load_network_spec`;
* :mod:`.layout`: the names of the edges, lanes and signals of a built network
  (:class:`Layout`) and the naming rules;
* :mod:`.generate`: the plain XML (nodes, edges, connections) for netconvert;
* :mod:`.build`: netconvert, the cache of built networks, :func:`load_network`.

Lengths are in m, speeds in km/h. See docs/CORRIDOR.md ("Networks") for the three networks.
"""
from ftc_contracts.config import ConfigError
from ftc_contracts.signals import APPROACHES, MOVEMENTS

from .build import (BuiltNetwork, NetworkBuildError, build_network, cache_dir, find_binary,
                    load_network)
from .layout import (ARRIVES_FROM, LEAVES_BY, MOVEMENT_LANES, IntersectionLayout, Layout,
                     SectionLayout)
from .spec import (ArterialSpec, FreewaySpec, IncidentSite, NetworkSpec, SectionSpec,
                   load_network_spec)

__all__ = ['APPROACHES', 'MOVEMENTS', 'LEAVES_BY', 'ARRIVES_FROM', 'MOVEMENT_LANES',
           'ArterialSpec', 'BuiltNetwork', 'ConfigError', 'FreewaySpec', 'IncidentSite',
           'IntersectionLayout', 'Layout', 'NetworkBuildError', 'NetworkSpec', 'SectionLayout',
           'SectionSpec', 'build_network', 'cache_dir', 'find_binary', 'load_network',
           'load_network_spec']
