# SPDX-License-Identifier: Apache-2.0
# The no-droplet and footprint tests composite with DifferentialComposite.
if(TARGET dfx_op_diffcomp)
    target_link_libraries(${target} PRIVATE dfx_op_diffcomp)
endif()
