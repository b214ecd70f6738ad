# SPDX-License-Identifier: Apache-2.0
# The fixtures build real height fields with StrokeToHeightfield
# (droplet_fixtures.h); resting DEPENDS on heightfield, so its library comes
# with dfx_op_resting.
dfx_test_uses(heightfield)
