"""Physical domains and the mobility (force-current) analogy, as data the code uses."""
from .domains import DOMAINS, Domain, ELECTRICAL, ROTATIONAL, TRANSLATIONAL, domain
from .mobility import MOBILITY, Analog, analog_of

__all__ = ["DOMAINS", "Domain", "ELECTRICAL", "ROTATIONAL", "TRANSLATIONAL", "domain",
           "MOBILITY", "Analog", "analog_of"]
