# SPDX-License-Identifier: Apache-2.0
"""Helpers shared by the tests: processes, DDS listeners, sample messages."""
