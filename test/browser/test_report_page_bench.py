"""The report page benchmark measures the page it says (a short run; the record: 200 s)."""

from cnf_fuzzy_ros.benchmarks import report_page_bench


def test_the_bench_opens_the_six_joint_four_controller_page_and_counts_what_it_shows():
    document = report_page_bench.run(duration=0.5, opens=1)
    n = document['case']['joints']
    assert n == 6 and document['case']['controllers'] == ['cnf', 'af', 'cnf_af1', 'cnf_af2']
    # q_d + 4 q, 4 e, 4 tau, F and M fhat of the 3 adaptive runs per joint; 3 ||theta||
    assert document['traces'] == n * (1 + 4 + 4 + 4 + 2 * 3) + 3
    # 500 samples per curve: short enough to be shown whole
    assert document['points_shown'] == document['traces'] * 500
    assert len(document['open_s']) == 1 and document['open_s'][0] > 0.0
    assert document['met']['size_mb'] == (document['size_mb'] <= 10.0)
