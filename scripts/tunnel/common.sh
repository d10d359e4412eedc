# Names shared by run.sh, side-b.sh and down.sh (sourced, not run).
# One tunnelled run at a time: these are fixed.
STATE=/run/vantage-tunnel
NETNS_A=vtun-a
NETNS_B=vtun-b
VETH_A=vtun-a0
VETH_B=vtun-b0
ADDR_A=10.250.66.1
ADDR_B=10.250.66.2
PORT=7447
# iceoryx2's default root path; side B gets an empty tmpfs here and on /dev/shm.
IOX2_ROOT=/tmp/iceoryx2
