# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
