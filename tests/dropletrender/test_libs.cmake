# SPDX-License-Identifier: Apache-2.0
# The no-droplet and footprint tests composite with DifferentialComposite.
dfx_test_uses(diffcomp)
