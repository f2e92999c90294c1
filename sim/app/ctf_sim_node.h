/*
 * ctf_sim_node.h - `ctf-sim run`: the plant as an LCM node (docs/sil.md).
 */
#ifndef CTF_SIM_NODE_H
#define CTF_SIM_NODE_H

/* Exit statuses of `ctf-sim run` (docs/sil.md). */
#define CTF_SIM_EXIT_OK 0       /* the scenario's end was reached */
#define CTF_SIM_EXIT_USAGE 2    /* bad arguments or scenario */
#define CTF_SIM_EXIT_LOST 3     /* a command did not arrive after the bounded re-sends */
#define CTF_SIM_EXIT_GUARD 4    /* stopped at a divergence guard */
#define CTF_SIM_EXIT_INTERNAL 5 /* LCM or model failure */

/* argv[0] is "run"; returns the process exit status. */
int ctf_sim_node_main(int argc, char **argv);

#endif /* CTF_SIM_NODE_H */
