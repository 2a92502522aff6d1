# A result file written without Python: the closed-form small-strain solution of a sphere with
# constant capillary permeability Lp and p(1) = 0 (Gamma = inf), p = Y (1 - sinh(k r) / (r sinh k)),
# u = r^-2 int_0^r s^2 (p + c) ds / M, c = -3 int_0^1 s^2 p ds, k = sqrt(Lp), on n + 1 nodes.
# Usage: awk -v n=40 -v Lp=4 -f closed_form.awk
function sinh(x) { return (exp(x) - exp(-x)) / 2 }
function cosh(x) { return (exp(x) + exp(-x)) / 2 }
function I(r) {   # int_0^r s^2 p ds
    return Y * r * r * r / 3 - Y / sinh(k) * (r * cosh(k * r) / k - sinh(k * r) / (k * k))
}
BEGIN {
    Y = 1; lam = 0.5; mu = 0.25; M = lam + 2 * mu; k = sqrt(Lp)
    c = -3 * I(1)
    printf "# edema-verify result 1\n# kinematics = small\n# regime = steady\n"
    printf "# Lp = %g\n# gamma = inf\n# Y = %g\n# lam = %g\n# mu = %g\n# solver = closed_form.awk\n", Lp, Y, lam, mu
    print "resolution,R,p,u,J"
    for (i = 0; i <= n; i++) {
        r = i / n
        if (r == 0) { p = Y * (1 - k / sinh(k)); u = 0; e = (p + c) / M }
        else { p = Y * (1 - sinh(k * r) / (r * sinh(k))); u = (I(r) + c * r * r * r / 3) / (M * r * r); e = (p + c) / M }
        printf "%d,%.17g,%.17g,%.17g,%.17g\n", n, r, p, u, 1 + e
    }
}
