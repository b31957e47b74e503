import java.io.BufferedReader;
import java.io.FileReader;
import java.io.InputStreamReader;
import weka.classifiers.trees.J48;
import weka.core.Instances;
import weka.core.Utils;

/** Test helper: for each stdin line "train.arff test.arff [J48 options]", print J48's tree
 *  and its predictions for the test rows, then a line "@@END". */
public class J48Batch {
  public static void main(String[] args) throws Exception {
    BufferedReader in = new BufferedReader(new InputStreamReader(System.in));
    String line;
    while ((line = in.readLine()) != null) {
      String[] parts = line.trim().split(" ");
      Instances train = new Instances(new BufferedReader(new FileReader(parts[0])));
      train.setClassIndex(train.numAttributes() - 1);
      Instances test = new Instances(new BufferedReader(new FileReader(parts[1])));
      test.setClassIndex(test.numAttributes() - 1);
      String[] options = new String[parts.length - 2];
      System.arraycopy(parts, 2, options, 0, options.length);
      J48 tree = new J48();
      tree.setOptions(options);
      tree.buildClassifier(train);
      System.out.println(tree.toString());
      System.out.println("@@PREDICTIONS");
      for (int i = 0; i < test.numInstances(); i++) {
        System.out.println(train.classAttribute().value((int) tree.classifyInstance(test.instance(i))));
      }
      System.out.println("@@END");
      System.out.flush();
    }
  }
}
