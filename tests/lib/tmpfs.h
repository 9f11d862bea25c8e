/* tmpfs.h - a small file system that can run full, for the disk-full
 * batch tests: a tmpfs of a given size mounted on a folder (root only),
 * detached again if the test is stopped; and a check that every output
 * file in a tree is whole. */
#ifndef EMA_TEST_TMPFS_H
#define EMA_TEST_TMPFS_H

/* Mount a tmpfs with the mount options opts ("size=256k") on dir and
 * arrange for SIGTERM/SIGINT to detach it; 0 on success. */
int tmpfs_mount(const char *dir, const char *opts);

/* Unmount what tmpfs_mount mounted; 0 on success. */
int tmpfs_unmount(const char *dir);

/* Bytes the files under dir take on a tmpfs (whole 4 kB pages). */
long long tmpfs_tree_bytes(const char *dir);

/* Walk the tree: every .json parses, every .uff reads, every .html ends
 * with </html>, no ".NAME.tmp.PID" temporary is left.  Returns the number
 * of files at fault (the first one into bad, size n) and the number of
 * files seen in *files. */
int tmpfs_tree_whole(const char *dir, int *files, char *bad, int n);

#endif
