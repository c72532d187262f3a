# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""Helpers of the tests (and benchmarks): not part of the installed package."""
