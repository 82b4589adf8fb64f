"""Pure optimizers: the IPOPT wrapper, scaling, Box's Complex method, outer criteria."""
