# SPDX-License-Identifier: BSD-3-Clause
"""What every block shares: array checks at the NumPy boundary, settings as data (and their
bridge to the C++ params structs), rotations and headings."""
