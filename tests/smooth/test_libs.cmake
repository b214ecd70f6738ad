# SPDX-License-Identifier: Apache-2.0
# The tests smooth real resting (from StrokeToHeightfield height fields) and
# hanging droplet meshes.
dfx_test_uses(resting hanging heightfield)
