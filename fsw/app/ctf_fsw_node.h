/*
 * ctf_fsw_node.h - `ctf-fsw run`: the flight software as an LCM node (docs/sil.md).
 */
#ifndef CTF_FSW_NODE_H
#define CTF_FSW_NODE_H

#define CTF_FSW_EXIT_OK 0       /* the plant's END_OF_RUN was answered */
#define CTF_FSW_EXIT_USAGE 2    /* bad arguments or table */
#define CTF_FSW_EXIT_IDLE 3     /* no state message within --idle-timeout-s */
#define CTF_FSW_EXIT_INTERNAL 5 /* LCM failure */

/* argv holds the options that follow "run" (argv[0] is the first option); returns the
 * process exit status. */
int ctf_fsw_node_main(int argc, char **argv);

#endif /* CTF_FSW_NODE_H */
