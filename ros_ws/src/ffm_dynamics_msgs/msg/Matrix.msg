# SPDX-License-Identifier: Apache-2.0
# A dense real matrix, row-major: element (i, j) is data[i * cols + j].
# Units are those of the quantity the enclosing field names.
# Rows and columns indexing generalized coordinates follow the order
# [base linear (3), base angular (3), arm joints (n)] unless the enclosing field says otherwise.

uint32 rows  # number of rows
uint32 cols  # number of columns
float64[] data  # rows * cols entries, row-major
