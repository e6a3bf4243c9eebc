/* Small dense matrices (row major, n <= LA_MAX) for the observer's design at initialisation:
   products, the matrix exponential and the inverse of an innovation covariance. Plain C. */
#ifndef THROW_LINALG_H
#define THROW_LINALG_H

#define LA_MAX 16

/* C = A B, all n x n (C may not alias A or B). */
void mat_mul(int n, const double *A, const double *B, double *C);

/* E = exp(A), n x n, n <= LA_MAX: scaling to ||A / 2^s||_inf <= 0.5, Taylor polynomial of
   degree 18 (remainder < 0.5^19 / 19! ~ 1e-23), s squarings. Returns 0 (E untouched) when n is
   out of range or A is not finite. */
int expm_n(int n, const double *A, double *E);

/* Ai = A^-1 for a symmetric positive definite n x n matrix, n <= 3 (Cholesky). Returns 0 when A
   is not positive definite. */
int spd_inverse(int n, const double *A, double *Ai);

#endif
