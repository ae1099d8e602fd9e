"""Generic scenarios: your plant, your data, the offline trial loop.

==========================  =============================================================
:mod:`.schema`              the TOML schema: tables, keys, units, checks
:mod:`.data`                CSV files: FRFs, impulse responses, references, trial signals
:mod:`.build`               plants from tf/zpk/ss or impulse data, lifting, law, certificate
:mod:`.jobs`                ``liftedilc certify`` on a generic scenario
:mod:`.synthesize`          ``liftedilc synthesize`` on a generic scenario: robust Q and L
:mod:`.trials`              ``liftedilc init`` / ``liftedilc learn``: the offline trial loop
==========================  =============================================================

The schema is documented in ``docs/command-line.md``.
"""

from .build import ScenarioModel, build_model, certify_model, frequency_check, system
from .schema import GenericScenario, is_generic, load_generic, parse_generic, read_toml
from .synthesize import synthesize_generic_file

__all__ = ["GenericScenario", "ScenarioModel", "is_generic", "load_generic", "parse_generic",
           "read_toml", "build_model", "certify_model", "frequency_check", "system",
           "synthesize_generic_file"]
