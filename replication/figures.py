"""Every figure from the cached results (no solving)."""

from replication import fig1_initial_trajectory, fig2_optimized_trajectory, fig3_sum_rate, fig4_convergence


def main() -> None:
    print("figures:")
    for mod in (fig1_initial_trajectory, fig2_optimized_trajectory, fig3_sum_rate, fig4_convergence):
        mod.main()
        print(f"  {mod.__name__.split('.')[-1]}: written")


if __name__ == "__main__":
    main()
