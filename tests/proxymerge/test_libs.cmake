# SPDX-License-Identifier: Apache-2.0
# The fixtures make real proxies with ProxyGeometry's C++ form.
dfx_test_uses(proxy)
